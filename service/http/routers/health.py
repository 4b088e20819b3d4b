"""Liveness (with the core that runs), readiness and metrics."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse, Response

from planner import core
from service.http.metrics import CONTENT_TYPE
from service.models import Readiness

router = APIRouter(tags=["health"])


@router.get("/healthz")
def healthz() -> dict:
    """Alive; `core` says which core runs the hot loops: "compiled" (`planner._core`) or "numpy"
    (the references, when the compiled module is missing)."""
    return {"status": "ok", "core": core.CORE}


@router.get("/readyz", response_model=Readiness,
            responses={503: {"model": Readiness, "description": "the pool cannot serve now (see Retry-After)"}})
async def readyz(request: Request):
    """200 while the pool can serve: warmed up, not shutting down, every worker alive. `jobs`
    says whether the jobs can be served (with Redis: whether it answers now); a Redis outage
    leaves the synchronous endpoints serving, so it does not make this 503."""
    pool = request.app.state.pool
    backend = getattr(request.app.state, "jobs", None)
    jobs = {"ready": False, "detail": "starting"} if backend is None else await backend.ready()
    if pool is not None and pool.serving():
        return {"status": "ready", "jobs": jobs}
    state = "starting" if pool is None or not pool.ready else "shutting down" if pool.closing else "recovering"
    return JSONResponse({"status": state, "jobs": jobs}, status_code=503, headers={"Retry-After": "1"})


@router.get("/metrics", response_class=Response)
def metrics(request: Request) -> Response:
    return Response(request.app.state.metrics.render(), media_type=CONTENT_TYPE)
