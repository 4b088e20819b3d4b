"""A job's work, run in a worker process (the service's pool, or an `nbar worker`'s): preparing a
submission, running one chunk of its items, rendering a stored answer in another format.

A submission is `{"operation": "plan" | "refine" | "topology", "request": body}` or
`{"operation": "batch", "request": {"operation", "items": [body, ...]}}`. A single request is
validated and checked against the caps when it is submitted (422 / 413 at once); a batch's items
only when they run, each item's error in its own line, so one bad item fails nothing else.
Items are split into chunks of `chunk_size`, the unit a worker takes.
"""

from __future__ import annotations

from dataclasses import dataclass

import orjson

from .. import jobs
from ..body import InvalidBody, validate
from ..caps import Caps, TooLarge
from ..errors import described
from ..export import JSON
from ..jobs import Answer
from ..mechanisms import resolve
from .records import ITEM_OPERATIONS, OPERATIONS, job_id

#: Media type of a batch's lines.
NDJSON = "application/x-ndjson"


@dataclass(frozen=True)
class Prepared:
    """A submission made ready: its `id`, `operation`, `item_operation`, `total` items and the
    chunks (each a JSON array of item bodies)."""

    id: str
    operation: str
    item_operation: str
    total: int
    chunk_size: int
    chunks: list[bytes]


def _invalid(loc: list, msg: str) -> InvalidBody:
    return InvalidBody([{"loc": ["body", *loc], "msg": msg, "type": "value_error"}])


def prepare(raw: bytes, caps: Caps, max_items: int, chunk_size: int) -> Prepared:
    """The submission in `raw` made ready (its id from its canonical JSON), or `InvalidBody`
    (422) / `TooLarge` (413)."""
    try:
        envelope = orjson.loads(raw)
    except orjson.JSONDecodeError as exc:
        raise _invalid([], f"the body is not JSON: {exc}") from None
    if not isinstance(envelope, dict) or set(envelope) - {"operation", "request"} or "request" not in envelope:
        raise _invalid([], 'expected {"operation": ..., "request": {...}}')
    operation, request = envelope.get("operation"), envelope["request"]
    if operation not in OPERATIONS:
        raise _invalid(["operation"], f"`operation` must be one of {', '.join(OPERATIONS)}, got {operation!r}")
    if not isinstance(request, dict):
        raise _invalid(["request"], "`request` must be an object (the endpoint's body)")
    canonical = orjson.dumps({"operation": operation, "request": request}, option=orjson.OPT_SORT_KEYS)
    if operation != "batch":
        try:
            req = validate(jobs.MODELS[operation], orjson.dumps(request))
        except InvalidBody as exc:  # located in the submission: under `request`
            raise InvalidBody([{**e, "loc": ["body", "request", *e["loc"][1:]]} for e in exc.detail]) from None
        caps.admit(req)
        return Prepared(job_id(canonical), operation, operation, 1, 1, [orjson.dumps([request])])
    if set(request) - {"operation", "items"}:
        raise _invalid(["request"], 'a batch\'s request is {"operation": ..., "items": [...]}')
    item_operation, items = request.get("operation"), request.get("items")
    if item_operation not in ITEM_OPERATIONS:
        raise _invalid(["request", "operation"], f"a batch's `operation` must be one of {', '.join(ITEM_OPERATIONS)}, "
                                                 f"got {item_operation!r}")
    if not isinstance(items, list) or not items:
        raise _invalid(["request", "items"], "`items` must be a non-empty list of request bodies")
    if len(items) > max_items:
        raise TooLarge(f"the batch has {len(items)} items, more than the {max_items} allowed (NBAR_MAX_BATCH_ITEMS)")
    chunks = [orjson.dumps(items[k:k + chunk_size]) for k in range(0, len(items), chunk_size)]
    return Prepared(job_id(canonical), operation, item_operation, len(items), chunk_size, chunks)


@dataclass(frozen=True)
class ChunkResult:
    """What a chunk gave: `body` (a single job's answer, or a batch chunk's ndjson lines),
    `failed` items, and for a single job that failed its `error` (`{"status", "detail"}`)."""

    body: bytes
    failed: int = 0
    error: dict | None = None


def _answer(operation: str, item: object, caps: Caps) -> bytes:
    if not isinstance(item, dict):
        raise _invalid([], "an item must be an object (the endpoint's body)")
    return jobs.request_job(operation, orjson.dumps(item), "json", caps).body


def run_chunk(operation: str, payload: bytes, start: int, batch: bool, caps: Caps) -> ChunkResult:
    """Run the items of one chunk (`payload`, a JSON array; the first has index `start`). For a
    batch, one line per item, in order: `{"index", "status": 200, "answer"}` or `{"index",
    "status", "error"}` with the status and body its endpoint would have answered."""
    items = orjson.loads(payload)
    if not batch:
        try:
            return ChunkResult(_answer(operation, items[0], caps))
        except Exception as exc:  # noqa: BLE001 - every failure becomes the job's error
            status, body = described(exc)
            return ChunkResult(b"", 1, {"status": status, **body})
    lines, failed = [], 0
    for k, item in enumerate(items):
        try:
            lines.append(b'{"index":%d,"status":200,"answer":%s}\n' % (start + k, _answer(operation, item, caps)))
        except Exception as exc:  # noqa: BLE001 - one item's error, in its own line
            status, body = described(exc)
            lines.append(orjson.dumps({"index": start + k, "status": status, "error": body}) + b"\n")
            failed += 1
    return ChunkResult(b"".join(lines), failed)


def render_stored(operation: str, batch: bool, payload: bytes, stored: bytes, fmt: str, joints: str | None,
                  joint: str | None) -> Answer:
    """A finished single job's stored answer in format `fmt`, any format of its endpoint
    (`payload` is its chunk, from which the request's description is resolved again); a batch's
    lines are streamed by the router as `ndjson` or `json`, and any other format is refused."""
    if batch:
        raise _invalid_format(fmt, "a batch's result is `ndjson` or `json`")
    if fmt == "json":
        return Answer(stored, JSON)
    if operation == "topology":
        raise _invalid_format(fmt, "a topology answer is `json` only")
    req = validate(jobs.MODELS[operation], orjson.dumps(orjson.loads(payload)[0]))
    return jobs.render(operation, resolve(req), orjson.loads(stored), fmt, joints, joint)  # type: ignore[arg-type]


def _invalid_format(fmt: str, why: str) -> InvalidBody:
    return InvalidBody([{"loc": ["query", "format"], "msg": f"`format={fmt}`: {why}", "type": "value_error"}])


__all__ = ["NDJSON", "ChunkResult", "Prepared", "prepare", "render_stored", "run_chunk"]
