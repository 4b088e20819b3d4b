"""POST /v1/refine: a smooth, exactly closed, timed path (plans first when given start and goal)."""

from __future__ import annotations

from fastapi import APIRouter

from .. import jobs
from ..deps import Format, PoolDep, SettingsDep
from ..models import ERRORS, JointTrajectory, RefineRequest, RefineResponse
from ._run import check_size, run

router = APIRouter(prefix="/v1", tags=["refine"])


@router.post("/refine", response_model=RefineResponse | JointTrajectory,
             responses={**ERRORS, 200: {"content": {"text/csv": {}, "application/x-npy": {}},
                                    "description": "the answer; CSV with ?format=csv, a .npy file with ?format=npy"}})
async def refine(req: RefineRequest, pool: PoolDep, settings: SettingsDep, format: Format = "json"):
    check_size(len(req.lengths), settings)
    time_limit = min(req.time_limit_s, settings.refine_time_limit_s)
    return await run(pool, settings, jobs.refine_job, req, format, time_limit)
