"""The ASGI app (`service.app:app`): routers, middleware, error handlers and the worker pool.

Middleware, outermost first: the door (refusals past the connection limit or the wait bound,
answered before the body is read); request id, log and metrics (and a JSON 500 for anything that
escapes); the API key, checked before any body is read; the body size limit (413 before
parsing, chunked bodies too); CORS when configured. Bodies are validated by `service.body`
(off the event loop when large). The lifespan starts and warms the pool, and on shutdown lets
in-flight jobs finish for `shutdown_grace_s` before it stops every worker.
"""

from __future__ import annotations

import gc
import logging
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager

from fastapi import FastAPI
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.cors import CORSMiddleware
from fastapi.openapi.utils import get_openapi

from planner import ConstructionError, FieldError, WorkLimitError, core
from service.body import InvalidBody, register_models
from service.caps import Caps, TooLarge
from service.endpoints import spool
from service.http.api_key import ApiKey
from service.http.body_limit import BodyLimit
from service.http.door import Door
from service.http.handlers import field_error, internal_error, invalid_body, jobs_unavailable, too_large, validation_error, work_limit
from service.http.metrics import Metrics
from service.http.request_log import RequestLog
from service.http.routers import examples, health, jobs, plan, plot, topology, viewer
from service.http.routers import refine as refine_router
from service.jobqueue.connection import JobsUnavailable
from service.logs import configure_logging
from service.models import JobSubmission, PlanRequest, PlotRequest, RefineRequest, TopologyRequest
from service.pool import WorkerPool
from service.settings import Settings, get_settings


def job_backend(settings: Settings, pool: Callable[[], WorkerPool]):
    """Redis and `nbar worker`s when NBAR_JOBS_URL is set, else this process and its pool."""
    if settings.jobs_url:
        from service.jobqueue.distributed import RedisJobs

        return RedisJobs(settings.jobs_url, settings.jobs_ttl_s, settings.job_timeout_s, settings.jobs_heartbeat_s)
    from service.jobqueue.embedded import EmbeddedJobs

    return EmbeddedJobs(pool, Caps.of(settings), settings.jobs_ttl_s, settings.job_timeout_s)


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()
    configure_logging(settings.log_level)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        if core.MISSING:  # said at every start: the numpy references run instead
            logging.getLogger("nbar.service").warning(core.MISSING)
        if getattr(app.state, "pool", None) is None:
            app.state.pool = WorkerPool.of(settings)
        spool.sweep()  # answers a killed server left behind
        await app.state.pool.warm_up()
        gc.collect()
        gc.freeze()  # what start-up made lives on: collections under load need not scan it
        app.state.jobs = job_backend(settings, lambda: app.state.pool)
        yield
        await app.state.jobs.close()
        app.state.pool.shutdown(settings.shutdown_grace_s)
        app.state.pool = None

    app = FastAPI(title="nbar", version="0.1.0", lifespan=lifespan,
                  description="Complete motion planning, smoothing and timing for planar closed-loop mechanisms.")
    app.state.settings = settings
    app.state.pool = None
    app.state.metrics = Metrics()
    app.state.metrics.watch_pool(lambda: app.state.pool)
    app.include_router(health.router)
    app.include_router(viewer.router)
    app.mount("/static", viewer.static_files(), name="static")
    for router in (topology.router, plan.router, refine_router.router, plot.router, examples.router, jobs.router):
        app.include_router(router)
    app.add_exception_handler(RequestValidationError, validation_error)  # type: ignore[arg-type]
    app.add_exception_handler(InvalidBody, invalid_body)  # type: ignore[arg-type]
    app.add_exception_handler(TooLarge, too_large)  # type: ignore[arg-type]
    app.add_exception_handler(JobsUnavailable, jobs_unavailable)
    app.add_exception_handler(FieldError, field_error)  # type: ignore[arg-type]
    app.add_exception_handler(WorkLimitError, work_limit)  # type: ignore[arg-type]  # more specific: wins
    app.add_exception_handler(ConstructionError, internal_error)  # more specific than FieldError: wins

    def openapi() -> dict:
        if app.openapi_schema is None:
            schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
            app.openapi_schema = register_models(schema, [TopologyRequest, PlanRequest, RefineRequest, PlotRequest],
                                                 {"JobSubmission": JobSubmission})
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
    if settings.cors_origins:
        app.add_middleware(CORSMiddleware, allow_origins=settings.cors_origins, allow_methods=["*"], allow_headers=["*"])
    app.add_middleware(BodyLimit, max_bytes=settings.max_body_bytes, read_timeout_s=settings.body_stall_s,
                       max_stream_bytes=settings.max_batch_bytes)
    app.add_middleware(ApiKey, key=settings.api_key)
    app.add_middleware(RequestLog, metrics=app.state.metrics)
    app.add_middleware(Door, pool=lambda: app.state.pool, metrics=app.state.metrics, timeout_s=settings.request_timeout_s,
                       max_connections=settings.max_connections)
    return app


app = create_app()
