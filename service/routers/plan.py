"""POST /v1/plan: existence and an exact path (json, csv, joint_trajectory or npy)."""

from __future__ import annotations

from fastapi import APIRouter

from .. import jobs
from ..deps import Format, PoolDep, SettingsDep
from ..models import ERRORS, JointTrajectory, PlanRequest, PlanResponse
from ._run import check_size, run

router = APIRouter(prefix="/v1", tags=["plan"])


@router.post("/plan", response_model=PlanResponse | JointTrajectory,
             responses={**ERRORS, 200: {"content": {"text/csv": {}, "application/x-npy": {}},
                                    "description": "the answer; CSV with ?format=csv, a .npy file with ?format=npy"}})
async def plan(req: PlanRequest, pool: PoolDep, settings: SettingsDep, format: Format = "json"):
    check_size(len(req.lengths), settings)
    return await run(pool, settings, jobs.plan_job, req, format)
