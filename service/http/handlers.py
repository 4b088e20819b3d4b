"""The app's error handlers (`service.errors` says what each error answers): input errors 422,
work caps 413, the jobs' Redis unreachable 503 with Retry-After, internal failures 500 as JSON
with the request id that the logs carry too."""

from __future__ import annotations

import logging

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from planner import ConstructionError, FieldError, WorkLimitError
from service.body import InvalidBody, bounded_errors
from service.caps import TooLarge
from service.errors import described, field_detail
from service.jobqueue.connection import RETRY_AFTER_S

log = logging.getLogger("nbar.service")


def request_id(request: Request) -> str:
    """The id `request_log.RequestLog` gave this request ("" outside the middleware)."""
    return str(getattr(request.state, "request_id", ""))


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
