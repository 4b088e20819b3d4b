"""Shared dependencies: settings, the worker pool, the API key check, export formats."""

from __future__ import annotations

import hmac
from typing import Annotated, Literal

from fastapi import Depends, Header, HTTPException, Query, Request

from .export import FORMATS
from .settings import Settings
from .workers import WorkerPool


def settings(request: Request) -> Settings:
    return request.app.state.settings


def pool(request: Request) -> WorkerPool:
    """The app's pool; created here on first use when no lifespan ran (in-process clients)."""
    state = request.app.state
    if getattr(state, "pool", None) is None:
        state.pool = WorkerPool(state.settings.workers, state.settings.queue, state.settings.refine_cache_size)
    return state.pool


def require_key(request: Request, authorization: Annotated[str | None, Header()] = None) -> None:
    """401 unless the request carries the API key (when one is set); compared in constant time."""
    key = request.app.state.settings.api_key
    if key and not hmac.compare_digest((authorization or "").encode(), f"Bearer {key}".encode()):
        raise HTTPException(401, "missing or wrong API key: send 'Authorization: Bearer <NBAR_API_KEY>'",
                            headers={"WWW-Authenticate": "Bearer"})


SettingsDep = Annotated[Settings, Depends(settings)]
PoolDep = Annotated[WorkerPool, Depends(pool)]
Format = Annotated[Literal[FORMATS],  # type: ignore[valid-type]
                   Query(description="json, csv, joint_trajectory or npy (the CSV's table as a float64 .npy file)")]
