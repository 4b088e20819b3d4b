"""What an error answers, stated once for the HTTP handlers (`service.http.handlers`), a
batch item's error line and a failed job: input errors are 422 in FastAPI's validation-error
shape, located at the field the error names (`FieldError.field`), their lists bounded and no
input echoed; a work cap is 413 with the limit and the estimate; internal failures (a planner
self-check, or any exception nobody expected) are 500, never a traceback or plain text.
"""

from __future__ import annotations

from planner import ConstructionError, FieldError, WorkLimitError
from service.body import InvalidBody
from service.caps import TooLarge


def _location(field: str) -> list[str | int]:
    """A dotted field as a location: `obstacles[2].disc.radius` -> `obstacles, 2, disc, radius`."""
    out: list[str | int] = []
    for part in field.split(".") if field else []:
        name, *indices = part.replace("]", "").split("[")
        out.append(name)
        out.extend(int(i) if i.isdigit() else i for i in indices)
    return out


def field_detail(exc: FieldError, where: str = "body") -> list[dict]:
    """FastAPI's 422 detail for a planner or refiner input error, at `[where, *field]` (a dotted
    field is a path, e.g. `mechanism.pivots`, with indices in brackets, `obstacles[2].polygon`;
    one starting with `query.` names a query parameter)."""
    parts = _location(exc.field or "")
    if parts[:1] == ["query"]:
        where, parts = "query", parts[1:]
    return [{"loc": [where, *parts], "msg": str(exc), "type": "value_error"}]


def described(exc: BaseException) -> tuple[int, dict]:
    """The HTTP status and JSON body of a job's exception, as `service.http.handlers` answers them (a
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
