"""POST /v1/plan: existence and an exact path (json, csv, joint_trajectory or npy)."""

from __future__ import annotations

from fastapi import APIRouter, Request

from service.body import request_body
from service.http.deps import Format, Joint, Joints
from service.http.routers._run import answer
from service.models import EXPORT_RESPONSES, JointTrajectory, LinkagePlanResponse, PlanRequest, PlanResponse

router = APIRouter(prefix="/v1", tags=["plan"])


@router.post("/plan", response_model=PlanResponse | LinkagePlanResponse | JointTrajectory, openapi_extra=request_body(PlanRequest),
             responses=EXPORT_RESPONSES)
async def plan(request: Request, format: Format = "json", joints: Joints = None, joint: Joint = None):
    return await answer(request, "plan", format, joints, joint)
