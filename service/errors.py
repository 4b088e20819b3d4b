"""Domain errors become 422 in FastAPI's validation-error shape, naming the field."""

from __future__ import annotations

import re

from fastapi import Request
from fastapi.responses import JSONResponse

_FIELD = re.compile(r"`([A-Za-z_]+)")


def domain_error(request: Request, exc: ValueError) -> JSONResponse:
    message = str(exc)
    match = _FIELD.search(message)
    where = "query" if request.method == "GET" else "body"
    loc = [where, match.group(1)] if match else [where]
    return JSONResponse(status_code=422, content={"detail": [{"loc": loc, "msg": message, "type": "value_error"}]})


def validation_error(request: Request, exc) -> JSONResponse:
    """FastAPI's 422 without echoing the input (a NaN or infinity there is not valid JSON)."""
    detail = [{"loc": list(e.get("loc", ())), "msg": e.get("msg", ""), "type": e.get("type", "")} for e in exc.errors()]
    return JSONResponse(status_code=422, content={"detail": detail})
