"""Running a job in the pool and turning overload, time-outs, dead workers and shutdown into HTTP
answers (503 with Retry-After, 504)."""

from __future__ import annotations

from typing import Any

from fastapi import HTTPException, Request
from fastapi.responses import Response, StreamingResponse

from service.body import INLINE_BYTES, validate
from service.caps import Caps
from service.endpoints import answers, spool
from service.http.deps import pool_of
from service.pool import Overloaded, ShuttingDown, TimedOut, WorkerDied


async def answer(request: Request, kind: str, fmt: str, joints: str | None = None, joint: str | None = None,
                 value: str = "angle") -> Response:
    """The answer of endpoint `kind` (a key of `answers.MODELS`) in format `fmt` (`joints`, `joint`:
    the joints of a timed export; `value`: a motor table's angle or torque). A small body is
    validated and checked against the caps here (no worker is used for a bad or oversized
    request); a large one goes to the worker as bytes."""
    raw = await request.body()
    caps = Caps.of(request.app.state.settings)
    body: Any = raw
    if len(raw) <= INLINE_BYTES:
        body = validate(answers.MODELS[kind], raw)
        caps.admit(body)
    path = spool.new_path()
    try:
        answer = await call(request, answers.request_job, kind, body, fmt, caps, joints, joint, path, value)
    except BaseException:
        spool.remove(path)  # a worker that died or timed out may have begun writing it
        raise
    return respond(request, answer)


def respond(request: Request, answer: answers.Answer) -> Response:
    """A job's answer as the response: its body, or its spooled file streamed (then removed)."""
    if answer.status == "fallback":
        request.app.state.metrics.fallbacks.inc()
    if answer.spooled:
        return StreamingResponse(spool.chunks(answer.spooled), media_type=answer.media,
                                 headers={"Content-Length": str(answer.size)})
    return Response(content=answer.body, media_type=answer.media)


async def call(request: Request, fn: Any, *args: Any) -> Any:
    """`fn(*args)`'s value, run in the app's pool within the request time limit; the pool's
    failures as HTTP answers."""
    settings = request.app.state.settings
    try:
        return await pool_of(request).run(settings.request_timeout_s, fn, *args)
    except Overloaded:
        raise HTTPException(503, "all workers are busy and the queue is full; retry shortly",
                            headers={"Retry-After": "1"}) from None
    except WorkerDied as exc:
        raise HTTPException(503, f"the worker running this request died (exit code {exc.args[0]}); it is being "
                                 "replaced: retry shortly", headers={"Retry-After": "2"}) from None
    except ShuttingDown:
        raise HTTPException(503, "the service is shutting down; retry on another replica",
                            headers={"Retry-After": "5"}) from None
    except TimedOut:
        raise HTTPException(504, f"the request took longer than {settings.request_timeout_s:g} s (NBAR_REQUEST_TIMEOUT_S); "
                                 "its work was stopped") from None
