"""Request bodies: validated by the endpoint's pydantic model with a bounded list of errors that
echoes no input (at most `MAX_ERRORS`, locations and messages cut short). A body up to
`INLINE_BYTES` is validated in the main process; a larger one goes to a worker process as bytes
(`service.endpoints.answers.request_job`), since validation holds the GIL and would stall every other request.

The routers read the body themselves, so `request_body` gives the OpenAPI `requestBody` that
documents it, and `register_models` adds the models to the OpenAPI components.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, TypeVar

from pydantic import BaseModel, TypeAdapter, ValidationError

#: Bodies up to this size are validated on the event loop (cheaper than a thread hop).
INLINE_BYTES = 64 * 1024
MAX_ERRORS = 20
LOC_CHARS = 64
MSG_CHARS = 300

M = TypeVar("M", bound=BaseModel)


class InvalidBody(Exception):
    """A body that fails its model: `detail` is the bounded list of errors (FastAPI's shape)."""

    def __init__(self, detail: list[dict]) -> None:
        super().__init__(f"{len(detail)} errors")
        self.detail = detail

    def __reduce__(self):
        return (type(self), (self.detail,))


def _cut(value: object, limit: int) -> object:
    if isinstance(value, str) and len(value) > limit:
        return value[:limit] + f"... ({len(value)} characters)"
    return value


#: The tags pydantic puts in a location after `mechanism` (the kind of mechanism it was read as).
MECHANISM_TAGS = ("pivots", "joints", "pylinkage")


def _untagged(loc: Sequence[object]) -> list[object]:
    """`loc` without the tag of the mechanism's kind: `mechanism.pivots.inertia.1` is the field
    `mechanism.inertia.1` of a mechanism read as pivots."""
    out = list(loc)
    for i in range(len(out) - 2, -1, -1):
        if out[i] == "mechanism" and out[i + 1] in MECHANISM_TAGS and i + 2 < len(out):
            del out[i + 1]
    return out


def bounded_errors(errors: Sequence[Mapping[str, Any]], where: str | None = "body") -> list[dict]:
    """FastAPI's error shape for pydantic `errors` (locations prefixed with `where` unless None):
    at most `MAX_ERRORS`, no input echoed."""
    prefix = [] if where is None else [where]
    out = [{"loc": [*prefix, *(_cut(x, LOC_CHARS) for x in _untagged(e.get("loc", ())))],
            "msg": _cut(str(e.get("msg", "")), MSG_CHARS), "type": str(e.get("type", ""))}
           for e in errors[:MAX_ERRORS]]
    if len(errors) > MAX_ERRORS:
        out.append({"loc": prefix, "msg": f"... and {len(errors) - MAX_ERRORS} more errors", "type": "too_many_errors"})
    return out


def validate(model: type[M], raw: bytes) -> M:
    """`raw` as `model`, or `InvalidBody` with the bounded errors."""
    try:
        return model.model_validate_json(raw)
    except ValidationError as exc:
        raise InvalidBody(bounded_errors(exc.errors(include_url=False, include_input=False))) from None


def request_body(model: type[BaseModel]) -> dict[str, Any]:
    """`openapi_extra` documenting a `body_of(model)` body."""
    return {"requestBody": {"required": True, "content": {"application/json": {
        "schema": {"$ref": f"#/components/schemas/{model.__name__}"}}}}}


def register_models(schema: dict, models: list[type[BaseModel]], unions: dict[str, Any] | None = None) -> dict:
    """Add `models` (and the models they use) to the OpenAPI `schema`'s components, and each of
    `unions` (name -> an annotated union type) under its name."""
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    named = [(m.__name__, TypeAdapter(m)) for m in models] + [(k, TypeAdapter(t)) for k, t in (unions or {}).items()]
    for model_name, adapter in named:
        js = adapter.json_schema(ref_template="#/components/schemas/{model}")
        for name, definition in js.pop("$defs", {}).items():
            components.setdefault(name, definition)
        components[model_name] = js
    return schema
