"""POST /v1/plot: the linkage at start and goal and the joint-angle trajectories (PNG or SVG)."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response

from service.body import request_body
from service.endpoints.export import IMAGES
from service.http.routers._run import answer
from service.models import ERRORS, PlotRequest

router = APIRouter(prefix="/v1", tags=["plot"])


@router.post("/plot", response_class=Response, openapi_extra=request_body(PlotRequest),
             responses={**ERRORS, 200: {"content": {"image/png": {}, "image/svg+xml": {}}, "description": "the picture"}})
async def plot(request: Request, format: Annotated[Literal[tuple(IMAGES)], Query()] = "png"):  # type: ignore[valid-type]
    return await answer(request, "plot", format)
