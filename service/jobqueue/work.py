"""A job's work, run in a worker process (the service's pool, or an `nbar worker`'s): preparing a
submission, running one chunk of its items, rendering a stored answer in another format.

A submission is `models.JobSubmission`: `{"operation": "plan" | "refine" | "topology",
"request": body}` or `{"operation": "batch", "request": {"operation", "items": [body, ...]}}`;
a batch's items may also arrive as ndjson lines (`ItemStream`). A single request is validated
and checked against the caps when it is submitted (422 / 413 at once); a batch's items only
when they run, each item's error in its own line, so one bad item fails nothing else. Items are
split into chunks of `chunk_size` (`policy`), and a chunk's answers are stored packed
(`packing`).
"""

from __future__ import annotations

import asyncio
import hashlib
from collections.abc import Iterable
from dataclasses import dataclass, field

import orjson
from pydantic import TypeAdapter, ValidationError

from service.body import InvalidBody, bounded_errors, validate
from service.caps import Caps, TooLarge
from service.endpoints import answers
from service.endpoints.answers import Answer, resolve
from service.endpoints.export import JSON
from service.errors import described
from service.jobqueue import packing
from service.jobqueue.records import ITEM_OPERATIONS, OPERATIONS, job_id
from service.models import BatchJob, JobSubmission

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


SUBMISSION: TypeAdapter = TypeAdapter(JobSubmission)
#: pydantic's errors for a missing or unknown `operation` (the union's tag).
_TAG_ERRORS = ("union_tag_invalid", "union_tag_not_found")


def _located(errors: list) -> list:
    """pydantic's errors of a submission, located as the body's fields: without the union's
    tag (`["plan", "request", ...]` is `["request", ...]`), a bad tag at `["operation"]`."""
    out = []
    for e in errors:
        if e["type"] in _TAG_ERRORS:
            tag = e.get("ctx", {}).get("tag")
            got = "it is missing" if tag is None else f"got {tag!r}"
            e = {**e, "loc": ("operation",), "msg": f"`operation` must be one of {', '.join(OPERATIONS)}: {got}"}
        else:
            e = {**e, "loc": tuple(e["loc"])[1:]}
        out.append(e)
    return out


def canonical(value: object) -> bytes:
    """`value` as canonical JSON (sorted keys): what a job's id is derived from."""
    return orjson.dumps(value, option=orjson.OPT_SORT_KEYS)


def batch_id(operation: str, items: Iterable[bytes]) -> str:
    """The id of a batch of `operation` over `items` (each its canonical JSON): the same for a
    JSON body and for the same items sent as ndjson lines."""
    digest = hashlib.sha256(b"batch\n" + operation.encode() + b"\n")
    for item in items:
        digest.update(item + b"\n")
    return job_id(digest.digest())


def _chunks(items: list[bytes], chunk_size: int) -> list[bytes]:
    """Canonical items joined into chunks: each a JSON array of `chunk_size` items."""
    return [b"[" + b",".join(items[k:k + chunk_size]) + b"]" for k in range(0, len(items), chunk_size)]


def prepare(raw: bytes, caps: Caps, max_items: int, chunk_size: int) -> Prepared:
    """The submission in `raw` made ready (its id from its canonical JSON), or `InvalidBody`
    (422) / `TooLarge` (413)."""
    try:
        envelope = orjson.loads(raw)
    except orjson.JSONDecodeError as exc:
        raise _invalid([], f"the body is not JSON: {exc}") from None
    try:
        submission = SUBMISSION.validate_python(envelope)
    except ValidationError as exc:
        raise InvalidBody(bounded_errors(_located(exc.errors(include_url=False, include_input=False)))) from None
    operation = submission.operation
    if not isinstance(submission, BatchJob):
        caps.admit(submission.request)
        return Prepared(job_id(canonical(envelope)), operation, operation, 1, 1, [orjson.dumps([envelope["request"]])])
    items = envelope["request"]["items"]
    if len(items) > max_items:
        raise TooLarge(f"the batch has {len(items)} items, more than the {max_items} allowed (NBAR_MAX_BATCH_ITEMS)")
    item_operation = submission.request.operation
    canon = [canonical(item) for item in items]
    return Prepared(batch_id(item_operation, canon), operation, item_operation, len(items), chunk_size,
                    _chunks(canon, chunk_size))


@dataclass
class ItemStream:
    """A batch's items arriving as ndjson (one request body per line, in order), chunked as they
    come: `feed` the body's pieces, then `close` for the prepared job. A line that is not a
    JSON object is a 422 naming its index; past `max_items` items, or a line of more than
    `max_line_bytes`, a 413."""

    operation: str
    max_items: int
    chunk_size: int
    max_line_bytes: int
    total: int = 0
    rest: bytes = b""
    chunks: list[bytes] = field(default_factory=list)
    current: list[bytes] = field(default_factory=list)
    digest: object = None

    def __post_init__(self) -> None:
        if self.operation not in ITEM_OPERATIONS:
            raise InvalidBody([{"loc": ["query", "operation"], "msg": f"a batch's `operation` must be one of "
                                f"{', '.join(ITEM_OPERATIONS)}, got {self.operation!r}", "type": "value_error"}])
        self.digest = hashlib.sha256(b"batch\n" + self.operation.encode() + b"\n")

    def _line(self, line: bytes) -> None:
        if not line.strip():
            return
        try:
            item = orjson.loads(line)
        except orjson.JSONDecodeError as exc:
            raise _invalid([self.total], f"line {self.total + 1} is not JSON: {exc}") from None
        if not isinstance(item, dict):
            raise _invalid([self.total], f"line {self.total + 1} must be an object (the endpoint's body)")
        if self.total >= self.max_items:
            raise TooLarge(f"the batch has more than the {self.max_items} items allowed (NBAR_MAX_BATCH_ITEMS)")
        canon = canonical(item)
        self.digest.update(canon + b"\n")  # type: ignore[attr-defined]
        self.current.append(canon)
        self.total += 1
        if len(self.current) == self.chunk_size:
            self.chunks.extend(_chunks(self.current, self.chunk_size))
            self.current = []

    def feed(self, data: bytes) -> None:
        lines = (self.rest + data).split(b"\n")
        self.rest = lines.pop()
        if len(self.rest) > self.max_line_bytes:
            raise TooLarge(f"line {self.total + 1} is longer than {self.max_line_bytes} bytes (NBAR_MAX_BODY_BYTES)")
        for line in lines:
            self._line(line)

    def close(self) -> Prepared:
        self._line(self.rest)
        self.rest = b""
        if self.current:
            self.chunks.extend(_chunks(self.current, self.chunk_size))
            self.current = []
        if not self.total:
            raise _invalid([], "the ndjson body holds no items (one request body per line)")
        return Prepared(job_id(self.digest.digest()), "batch", self.operation, self.total,  # type: ignore[attr-defined]
                        self.chunk_size, self.chunks)


@dataclass(frozen=True)
class ChunkResult:
    """What a chunk gave: `body` (a single job's answer, or a batch chunk's ndjson lines),
    `failed` items, and for a single job that failed its `error` (`{"status", "detail"}`)."""

    body: bytes
    failed: int = 0
    error: dict | None = None


def _body(item: object) -> bytes | InvalidBody:
    """An item's body, or its 422 when it is not an object."""
    return orjson.dumps(item) if isinstance(item, dict) else _invalid([], "an item must be an object (the endpoint's body)")


def run_chunk(operation: str, payload: bytes, start: int, batch: bool, caps: Caps) -> ChunkResult:
    """Run the items of one chunk (`payload`, a JSON array; the first has index `start`); the
    answers packed (`packing`). For a batch, one line per item, in order: `{"index", "status":
    200, "answer"}` or `{"index", "status", "error"}` with the status and body its endpoint
    would have answered."""
    outcomes = answers.answers_of(operation, [_body(item) for item in orjson.loads(payload)], caps)
    packer = packing.Packer()
    if not batch:
        if isinstance(outcomes[0], Exception):  # every failure becomes the job's error
            status, body = described(outcomes[0])
            return ChunkResult(b"", 1, {"status": status, **body})
        packer.add(outcomes[0])
        return ChunkResult(packer.pack(lines=False))
    failed = 0
    for k, outcome in enumerate(outcomes):
        if isinstance(outcome, Exception):  # one item's error, in its own line
            status, body = described(outcome)
            packer.add({"index": start + k, "status": status, "error": body})
            failed += 1
        else:
            packer.add({"index": start + k, "status": 200, "answer": outcome})
    return ChunkResult(packer.pack(lines=True), failed)


def unpacked(stored: bytes) -> bytes:
    """A stored chunk's JSON (its lines, or a single job's answer); nothing for nothing."""
    return packing.unpack(stored) if stored else b""


#: Stored chunks up to this many bytes are unpacked on the event loop (about 0.1 ms; a thread's
#: round trip costs more), larger ones in a thread.
INLINE_UNPACK_BYTES = 16 << 10


async def unpacked_off_loop(stored: bytes) -> bytes:
    """`unpacked`, in a thread unless `stored` is small enough for the event loop."""
    if len(stored) <= INLINE_UNPACK_BYTES:
        return unpacked(stored)
    return await asyncio.to_thread(unpacked, stored)


def render_stored(operation: str, batch: bool, payload: bytes, stored: bytes, fmt: str, joints: str | None,
                  joint: str | None, value: str = "angle") -> Answer:
    """A finished single job's stored answer in format `fmt`, any format of its endpoint
    (`payload` is its chunk, from which the request's description is resolved again); a batch's
    lines are streamed by the router as `ndjson` or `json`, and any other format is refused."""
    if batch:
        raise _invalid_format(fmt, "a batch's result is `ndjson` or `json`")
    if fmt == "json":
        return Answer(stored, JSON)
    if operation == "topology":
        raise _invalid_format(fmt, "a topology answer is `json` only")
    req = validate(answers.MODELS[operation], orjson.dumps(orjson.loads(payload)[0]))
    return answers.render(operation, resolve(req), orjson.loads(stored), fmt, joints, joint,
                          value=value)


def _invalid_format(fmt: str, why: str) -> InvalidBody:
    return InvalidBody([{"loc": ["query", "format"], "msg": f"`format={fmt}`: {why}", "type": "value_error"}])


__all__ = ["NDJSON", "ChunkResult", "ItemStream", "Prepared", "batch_id", "prepare", "render_stored", "run_chunk", "unpacked",
           "unpacked_off_loop"]
