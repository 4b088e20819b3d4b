"""Liveness, readiness and metrics."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse, Response

from ..metrics import CONTENT_TYPE

router = APIRouter(tags=["health"])


@router.get("/healthz")
def healthz() -> dict:
    return {"status": "ok"}


@router.get("/readyz")
def readyz(request: Request):
    """200 while the pool can serve: warmed up, not shutting down, every worker alive."""
    pool = request.app.state.pool
    if pool is not None and pool.serving():
        return {"status": "ready"}
    state = "starting" if pool is None or not pool.ready else "shutting down" if pool.closing else "recovering"
    return JSONResponse({"status": state}, status_code=503, headers={"Retry-After": "1"})


@router.get("/metrics", response_class=Response)
def metrics(request: Request) -> Response:
    return Response(request.app.state.metrics.render(), media_type=CONTENT_TYPE)
