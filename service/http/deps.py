"""Shared dependencies: settings, the worker pool, export formats."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import Depends, Query, Request

from service.endpoints.export import FORMATS
from service.pool import WorkerPool
from service.settings import Settings


def settings(request: Request) -> Settings:
    return request.app.state.settings


def pool_of(request: Request) -> WorkerPool:
    """The app's pool; created here on first use when no lifespan ran (in-process clients)."""
    state = request.app.state
    if getattr(state, "pool", None) is None:
        state.pool = WorkerPool.of(state.settings)
    return state.pool


SettingsDep = Annotated[Settings, Depends(settings)]
Format = Annotated[Literal[FORMATS],  # type: ignore[valid-type]
                   Query(description="json, csv, joint_trajectory, npy (the CSV's table as a float64 .npy file) or "
                                     "motor_csv (time,value lines of one joint); the timed ones only from /v1/refine")]
Joints = Annotated[str | None, Query(description="format=joint_trajectory: the joints to export, comma-separated "
                                                 "names or indices (default all)")]
Joint = Annotated[str | None, Query(description="format=motor_csv: the joint (a name or an index)")]
Value = Annotated[Literal["angle", "torque"], Query(description="format=motor_csv: the joint's angle (default) or its "
                                                                "motor's torque (a mechanism with inertia and actuated joints)")]
