"""POST /v1/topology: kind, long links, components, dimension, and checks of configurations."""

from __future__ import annotations

from fastapi import APIRouter, Request

from service.body import request_body
from service.http.routers._run import answer
from service.models import ERRORS, LinkageTopologyResponse, TopologyRequest, TopologyResponse

router = APIRouter(prefix="/v1", tags=["topology"])


@router.post("/topology", response_model=TopologyResponse | LinkageTopologyResponse, openapi_extra=request_body(TopologyRequest),
             responses={k: ERRORS[k] for k in (400, 401, 413, 422)})
async def topology(request: Request):
    return await answer(request, "topology", "json")
