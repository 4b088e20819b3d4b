"""The ASGI app (`service.app:app`): routers, middleware, error handlers and the worker pool."""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import Depends, FastAPI
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.cors import CORSMiddleware

from planner import ConstructionError, FieldError

from .body_limit import BodyLimit
from .deps import require_key
from .errors import field_error, internal_error, validation_error
from .logs import configure_logging
from .metrics import Metrics
from .request_log import RequestLog
from .routers import examples, health, plan, plot, topology, viewer
from .routers import refine as refine_router
from .settings import Settings, get_settings
from .workers import WorkerPool


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()
    configure_logging(settings.log_level)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        if getattr(app.state, "pool", None) is None:
            app.state.pool = WorkerPool(settings.workers, settings.queue, settings.refine_cache_size)
        await app.state.pool.warm_up()
        yield
        app.state.pool.shutdown()
        app.state.pool = None

    app = FastAPI(title="nbar", version="0.1.0", lifespan=lifespan,
                  description="Complete motion planning, smoothing and timing for planar closed-loop mechanisms.")
    app.state.settings = settings
    app.state.pool = None
    app.state.metrics = Metrics()
    app.include_router(health.router)
    app.include_router(viewer.router)
    app.mount("/static", viewer.static_files(), name="static")
    for router in (topology.router, plan.router, refine_router.router, plot.router, examples.router):
        app.include_router(router, dependencies=[Depends(require_key)])
    app.add_exception_handler(RequestValidationError, validation_error)  # type: ignore[arg-type]
    app.add_exception_handler(FieldError, field_error)  # type: ignore[arg-type]
    app.add_exception_handler(ConstructionError, internal_error)  # more specific than FieldError: wins
    if settings.cors_origins:
        app.add_middleware(CORSMiddleware, allow_origins=settings.cors_origins, allow_methods=["*"], allow_headers=["*"])
    app.add_middleware(BodyLimit, max_bytes=settings.max_body_bytes)
    app.add_middleware(RequestLog, metrics=app.state.metrics)
    return app


app = create_app()
