"""/v1/jobs: submit (202 with the job's id and URL; a batch's items also as an ndjson stream),
poll (a long poll with `wait`), fetch the result in any format of the operation (a batch's as
ndjson or a JSON array), cancel (api.md, "Jobs")."""

from __future__ import annotations

import re
from collections.abc import AsyncIterator
from typing import Annotated, Literal

from fastapi import APIRouter, HTTPException, Query, Request
from fastapi.responses import JSONResponse, Response, StreamingResponse

from service.body import INLINE_BYTES, InvalidBody
from service.caps import Caps
from service.endpoints.export import FORMATS
from service.http.deps import Joint, Joints, Value
from service.http.routers._run import call
from service.jobqueue import work
from service.jobqueue.records import FINAL, JobRecord, JobStatus
from service.models import ERRORS, ErrorMessage, ItemOperation, JobAccepted, JobSubmission, JobView, Responses

router = APIRouter(prefix="/v1", tags=["jobs"])
ID = re.compile(r"^[0-9a-f]{32}$")
#: The longest long poll (seconds).
MAX_WAIT_S = 60.0
NOT_FOUND: Responses = {404: {"model": ErrorMessage, "description": "no such job, or its answer has expired"}}
NOT_DONE: Responses = {409: {"model": ErrorMessage, "description": "the job is not done (or, to cancel, already finished)"}}
UNAVAILABLE: Responses = {503: {"model": ErrorMessage, "description": "overloaded, or the jobs' Redis cannot be reached now "
                                                          "(see Retry-After)"}}
JobFormat = Annotated[Literal[(*FORMATS, "ndjson")],  # type: ignore[valid-type]
                      Query(description="an endpoint's formats; a batch's result: ndjson (one line per item) or json")]
Wait = Annotated[float, Query(ge=0, le=MAX_WAIT_S, description="a long poll: answer once the job has finished, or "
                                                               "after this many seconds, whichever comes first")]
BatchOperation = Annotated[ItemOperation | None, Query(
    description="with an ndjson body (Content-Type: application/x-ndjson, one request body per line): the items' endpoint")]


def _jobs(request: Request):
    return request.app.state.jobs


def _missing(job_id: str) -> HTTPException:
    return HTTPException(404, f"no job {job_id!r} (unknown, or its answer was kept for NBAR_JOBS_TTL_S and has expired)")


async def _record(request: Request, job_id: str, wait: float = 0.0) -> JobRecord:
    if not ID.match(job_id):
        raise _missing(job_id)
    jobs = _jobs(request)
    rec = await (jobs.wait(job_id, wait) if wait else jobs.get(job_id))
    if rec is None:
        raise _missing(job_id)
    return rec


async def _streamed(request: Request, operation: str | None) -> work.Prepared:
    """A batch whose items arrive as ndjson lines, chunked as they come."""
    settings = request.app.state.settings
    if operation is None:
        raise InvalidBody([{"loc": ["query", "operation"], "type": "missing",
                            "msg": "an ndjson body is a batch's items: give `?operation=plan` (or refine, topology)"}])
    stream = work.ItemStream(operation, settings.max_batch_items, settings.batch_chunk_items, settings.max_body_bytes)
    async for piece in request.stream():
        stream.feed(piece)
    return stream.close()


@router.post("/jobs", status_code=202, response_model=JobAccepted,
             responses={**ERRORS, **UNAVAILABLE, 202: {"model": JobAccepted, "description": "the job (its URL also in `Location`)"}},
             openapi_extra={"requestBody": {"required": True, "content": {
                 "application/json": {"schema": {"$ref": "#/components/schemas/JobSubmission"}},
                 work.NDJSON: {"schema": {"type": "string", "description": "a batch's items, one request body per line "
                                                                           "(with ?operation=)"}}}}})
async def submit(request: Request, operation: BatchOperation = None):
    settings = request.app.state.settings
    if request.headers.get("content-type", "").split(";")[0].strip() == work.NDJSON:
        prepared = await _streamed(request, operation)
    else:
        raw = await request.body()
        args = (raw, Caps.of(settings), settings.max_batch_items, settings.batch_chunk_items)
        # a small body is prepared here (cheaper than a worker's round trip), a large one in a worker
        prepared = work.prepare(*args) if len(raw) <= INLINE_BYTES else await call(request, work.prepare, *args)
    rec = await _jobs(request).submit(prepared)
    url = f"/v1/jobs/{rec.id}"
    return JSONResponse({"id": rec.id, "status": str(rec.status), "url": url}, status_code=202, headers={"Location": url})


@router.get("/jobs/{job_id}", response_model=JobView, responses={**ERRORS, **NOT_FOUND, **UNAVAILABLE})
async def status(request: Request, job_id: str, wait: Wait = 0.0):
    return (await _record(request, job_id, wait)).view()


@router.get("/jobs/{job_id}/result", responses={**ERRORS, **NOT_FOUND, **NOT_DONE, **UNAVAILABLE, 200: {
    "content": {"application/json": {}, "text/csv": {}, "application/x-npy": {}, "application/x-ndjson": {}},
    "description": "the answer in `format` (a failed job answers its error's status and body instead)"}})
async def result(request: Request, job_id: str, format: JobFormat = "json", joints: Joints = None, joint: Joint = None,
                 value: Value = "angle"):
    rec = await _record(request, job_id)
    if rec.status == JobStatus.FAILED and rec.error is not None:
        error = dict(rec.error)
        return JSONResponse({k: v for k, v in error.items() if k != "status"}, status_code=int(error.get("status", 500)))
    if rec.status != JobStatus.DONE:
        progress = f" ({rec.done} of {rec.total} items done)" if rec.status not in FINAL else ""
        raise HTTPException(409, f"job {rec.id} is {rec.status}{progress}: its result is there once it is done")
    if rec.batch and format in ("ndjson", "json"):  # streamed chunk by chunk: a big batch is never all in memory
        return StreamingResponse(_lines(_jobs(request).outputs_of(rec.id), format == "json"),
                                 media_type=work.NDJSON if format == "ndjson" else "application/json")
    first, stored = await _jobs(request).stored(rec.id)
    if format == "json" and not rec.batch:
        return Response(stored, media_type="application/json")
    answer = await call(request, work.render_stored, rec.item_operation, rec.batch, first, stored, format, joints, joint,
                        value)
    return Response(answer.body, media_type=answer.media)


async def _lines(outputs: AsyncIterator[bytes], as_array: bool) -> AsyncIterator[bytes]:
    """A batch's chunks as ndjson, or as one JSON array of the lines."""
    first = True
    if as_array:
        yield b"["
    async for out in outputs:
        if not as_array:
            yield out
            continue
        for line in out.splitlines():
            yield (b"" if first else b",") + line
            first = False
    if as_array:
        yield b"]"


@router.delete("/jobs/{job_id}", response_model=JobView, responses={**ERRORS, **NOT_FOUND, **NOT_DONE, **UNAVAILABLE})
async def cancel(request: Request, job_id: str):
    rec = await _record(request, job_id)
    if rec.status in (JobStatus.DONE, JobStatus.FAILED):
        raise HTTPException(409, f"job {rec.id} has finished ({rec.status}): there is nothing to cancel")
    after = await _jobs(request).cancel(rec.id)
    if after is None:  # expired between the two looks
        raise _missing(job_id)
    return after.view()


__all__ = ["JobSubmission", "router"]
