"""POST /v1/refine: a smooth, exactly closed, timed path (plans first when given start and goal)."""

from __future__ import annotations

from fastapi import APIRouter, Request

from service.body import request_body
from service.http.deps import Format, Joint, Joints, Value
from service.http.routers._run import answer
from service.models import EXPORT_RESPONSES, JointTrajectory, LinkageRefineResponse, RefineRequest, RefineResponse

router = APIRouter(prefix="/v1", tags=["refine"])


@router.post("/refine", response_model=RefineResponse | LinkageRefineResponse | JointTrajectory, openapi_extra=request_body(RefineRequest),
             responses=EXPORT_RESPONSES)
async def refine(request: Request, format: Format = "json", joints: Joints = None, joint: Joint = None,
                 value: Value = "angle"):
    return await answer(request, "refine", format, joints, joint, value)
