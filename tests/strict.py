"""A TestClient that validates every JSON answer against its response model with
`extra="forbid"`, so a field an answer carries but its model does not declare (which a client
generated from the OpenAPI document would drop) fails the test that met it.

The model of an answer is its route's `response_model` (for a union such as `PlanResponse |
JointTrajectory`, whichever member fits), an error's is the `ERRORS` model of its status, and a
job's result is the answer of its operation (or a batch's lines).
"""

from __future__ import annotations

import re
from typing import Any

import httpx
import orjson
from fastapi.routing import APIRoute
from fastapi.testclient import TestClient
from pydantic import TypeAdapter

from service.models import (
    ERRORS,
    InternalError,
    JointTrajectory,
    LinkagePlanResponse,
    LinkageRefineResponse,
    LinkageTopologyResponse,
    PlanResponse,
    RefineResponse,
    TopologyResponse,
    WorkLimit,
)

#: The answers of a job's result, by what they can be.
_RESULT = TypeAdapter(PlanResponse | RefineResponse | TopologyResponse | LinkagePlanResponse | LinkageRefineResponse
                      | LinkageTopologyResponse
                      | JointTrajectory)
_BATCH_LINE = re.compile(rb'^\{"index":\d+,"status":')


def _error_model(status: int) -> TypeAdapter | None:
    if status == 500:
        return TypeAdapter(InternalError)
    if status == 413:
        return TypeAdapter(WorkLimit | ERRORS[413]["model"])  # type: ignore[operator]
    entry = ERRORS.get(status)
    return None if entry is None else TypeAdapter(entry["model"])


class StrictClient(TestClient):
    """`TestClient(app)` whose JSON answers are each validated as above (an AssertionError)."""

    def __init__(self, app: Any, *args: Any, **kwargs: Any) -> None:
        super().__init__(app, *args, **kwargs)
        self.models = [(route, TypeAdapter(route.response_model)) for route in app.routes
                       if isinstance(route, APIRoute) and route.response_model is not None]
        self.checked = 0

    def _model(self, request: httpx.Request) -> TypeAdapter | None:
        path = request.url.path
        if re.fullmatch(r"/v1/jobs/[0-9a-f]{32}/result", path):
            return _RESULT
        scope = {"type": "http", "path": path, "method": request.method, "root_path": ""}
        for route, adapter in self.models:
            match, _ = route.matches(scope)
            if match.name == "FULL":
                return adapter
        return None

    def request(self, *args: Any, **kwargs: Any) -> httpx.Response:  # type: ignore[override]
        response = super().request(*args, **kwargs)
        if response.headers.get("content-type", "").split(";")[0] != "application/json":
            return response
        data = orjson.loads(response.content)
        path = response.request.url.path
        ok = response.status_code < 400 or path == "/readyz"  # readiness answers its own model, 503 too
        model = self._model(response.request) if ok else _error_model(response.status_code)
        if model is None or (isinstance(data, list) and model is _RESULT):  # a batch's lines as a JSON array
            lines = data if isinstance(data, list) else []
            for line in lines:
                assert set(line) in ({"index", "status", "answer"}, {"index", "status", "error"}), line
                if "answer" in line:
                    _RESULT.validate_python(line["answer"], extra="forbid")
            return response
        try:
            model.validate_python(data, extra="forbid")
        except Exception as exc:  # noqa: BLE001 - named with the answer that failed
            raise AssertionError(f"{response.request.method} {response.request.url.path} answered "
                                 f"{response.status_code} outside its model: {exc}") from None
        self.checked += 1
        return response


__all__ = ["StrictClient"]
