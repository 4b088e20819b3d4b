"""Running a job in the pool and turning overload, time-outs, dead workers and shutdown into HTTP
answers (503 with Retry-After, 504); a client that leaves before its answer has its work dropped
or called off (logged as 499)."""

from __future__ import annotations

from typing import Any

from fastapi import HTTPException, Request
from fastapi.responses import Response, StreamingResponse

from service.admission import Cost
from service.body import INLINE_BYTES, validate
from service.caps import Caps, cost_of
from service.endpoints import answers, spool
from service.http.deps import pool_of
from service.http.door import SHUTTING_DOWN, hold
from service.pool import ClientGone, Overloaded, ShuttingDown, TimedOut, WorkerDied

#: The status logged for a request whose client left before its answer (nginx's).
CLIENT_GONE = 499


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
        answer = await call(request, answers.request_job, kind, body, fmt, caps, joints, joint, path, value,
                            cost=cost_of(kind, body))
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


async def _departure(request: Request) -> None:
    """Returns when the client has closed the connection (the body has been read)."""
    while (await request.receive())["type"] != "http.disconnect":
        pass


async def call(request: Request, fn: Any, *args: Any, cost: Cost | None = None) -> Any:
    """`fn(*args)`'s value, run in the app's pool within the request time limit, dropped or
    called off when the client leaves first; the pool's failures as HTTP answers."""
    settings = request.app.state.settings
    try:
        return await pool_of(request).run(settings.request_timeout_s, fn, *args, cost=cost, gone=_departure(request))
    except Overloaded as exc:
        request.app.state.metrics.refusals.labels(exc.refusal.reason).inc()
        await hold(exc.refusal)
        raise HTTPException(503, exc.refusal.detail, headers={"Retry-After": str(exc.refusal.retry_after_s)}) from None
    except ClientGone:
        raise HTTPException(CLIENT_GONE, "the client closed the connection before the answer; its work was "
                                         "dropped") from None
    except WorkerDied as exc:
        raise HTTPException(503, f"the worker running this request died (exit code {exc.args[0]}); it is being "
                                 "replaced: retry shortly", headers={"Retry-After": "2"}) from None
    except ShuttingDown:
        request.app.state.metrics.refusals.labels(SHUTTING_DOWN.reason).inc()
        raise HTTPException(503, SHUTTING_DOWN.detail, headers={"Retry-After": str(SHUTTING_DOWN.retry_after_s)}) from None
    except TimedOut:
        raise HTTPException(504, f"the request took longer than {settings.request_timeout_s:g} s (NBAR_REQUEST_TIMEOUT_S); "
                                 "its work was stopped") from None
