"""POST /v1/plot: the linkage at start and goal and the joint-angle trajectories (PNG or SVG)."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query
from fastapi.responses import Response

from .. import jobs
from ..deps import PoolDep, SettingsDep
from ..export import IMAGES
from ..models import ERRORS, PlotRequest
from ._run import check_size, run

router = APIRouter(prefix="/v1", tags=["plot"])


@router.post("/plot", response_class=Response,
             responses={**ERRORS, 200: {"content": {"image/png": {}, "image/svg+xml": {}}, "description": "the picture"}})
async def plot(req: PlotRequest, pool: PoolDep, settings: SettingsDep,
               format: Annotated[Literal[tuple(IMAGES)], Query()] = "png"):  # type: ignore[valid-type]
    check_size(len(req.lengths), settings)
    return await run(pool, settings, jobs.plot_job, req, format)
