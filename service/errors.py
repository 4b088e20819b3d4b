"""Error answers: input errors are 422 in FastAPI's validation-error shape, located at the field
the error names (`FieldError.field`), their lists bounded and no input echoed; a work cap is
413 with the limit and the estimate; internal failures (a planner self-check, or any exception
nobody expected) are 500 as JSON with the request id, never a traceback or plain text.
"""

from __future__ import annotations

import logging

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from planner import ConstructionError, FieldError, WorkLimitError

from .body import InvalidBody, bounded_errors
from .caps import TooLarge
from .jobqueue.connection import RETRY_AFTER_S

log = logging.getLogger("nbar.service")


def request_id(request: Request) -> str:
    """The id `request_log.RequestLog` gave this request ("" outside the middleware)."""
    return str(getattr(request.state, "request_id", ""))


def field_detail(exc: FieldError, where: str = "body") -> list[dict]:
    """FastAPI's 422 detail for a planner or refiner input error, at `[where, *field]` (a dotted
    field is a path, e.g. `mechanism.pivots`; one starting with `query.` names a query parameter)."""
    parts = exc.field.split(".") if exc.field else []
    if parts[:1] == ["query"]:
        where, parts = "query", parts[1:]
    return [{"loc": [where, *parts], "msg": str(exc), "type": "value_error"}]


def described(exc: BaseException) -> tuple[int, dict]:
    """The HTTP status and JSON body of a job's exception, as the handlers below answer them (a
    batch item's error line uses it too); None of the request's context is needed."""
    if isinstance(exc, InvalidBody):
        return 422, {"detail": exc.detail}
    if isinstance(exc, TooLarge):
        return 413, {"detail": str(exc.args[0])}
    if isinstance(exc, WorkLimitError):
        return 413, {"detail": str(exc), "limit": exc.limit, "estimate": exc.estimate}
    if isinstance(exc, ConstructionError):
        return 500, {"detail": str(exc)}
    if isinstance(exc, FieldError):
        return 422, {"detail": field_detail(exc)}
    return 500, {"detail": "internal error"}


def _answer(exc: BaseException) -> JSONResponse:
    status, body = described(exc)
    return JSONResponse(status_code=status, content=body)


def field_error(request: Request, exc: FieldError) -> JSONResponse:
    """422 for a planner or refiner input error (`field_detail`)."""
    where = "query" if request.method == "GET" else "body"
    return JSONResponse(status_code=422, content={"detail": field_detail(exc, where)})


def internal_error(request: Request, exc: Exception) -> JSONResponse:
    """500 with the request id for an internal check that failed (the client did nothing wrong)."""
    rid = request_id(request)
    log.error("internal error", extra={"fields": {"request_id": rid, "error": f"{type(exc).__name__}: {exc}"}})
    detail = str(exc) if isinstance(exc, ConstructionError) else "internal error"
    return JSONResponse(status_code=500, content={"detail": detail, "request_id": rid})


def validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
    """FastAPI's 422 (query parameters) without echoing the input, the list bounded."""
    return JSONResponse(status_code=422, content={"detail": bounded_errors(list(exc.errors()), None)})


def invalid_body(request: Request, exc: InvalidBody) -> JSONResponse:
    """422 for a body that fails its model (`service.body`: bounded, no input echoed)."""
    return _answer(exc)


def work_limit(request: Request, exc: WorkLimitError) -> JSONResponse:
    """413 when the answer would pass a work cap: the limit and how far the work had got."""
    return _answer(exc)


def too_large(request: Request, exc: TooLarge) -> JSONResponse:
    """413 for a request past a cap on links, knots x links or path size."""
    return _answer(exc)


def jobs_unavailable(request: Request, exc: Exception) -> JSONResponse:
    """503 with Retry-After while the jobs' Redis cannot be reached (the other endpoints serve on)."""
    return JSONResponse(status_code=503, content={"detail": str(exc)}, headers={"Retry-After": str(RETRY_AFTER_S)})
