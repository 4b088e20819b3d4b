"""ASGI middleware, outermost: the requests that will not be admitted are answered here, before
anything reads or parses their body, and before the request log and routing cost anything.

- A connection past `NBAR_MAX_CONNECTIONS` (marked by `protocol.HeaderTimeoutProtocol`) gets
  `503` and is closed.
- A POST to an endpoint that runs in the worker pool gets `503` when the pool would refuse it
  now (`WorkerPool.refusal`: the expected wait past `NBAR_MAX_WAIT_S`, or a full queue); when
  its body is large (past `body.INLINE_BYTES`, or chunked) the connection is closed too, so the
  body is not read only to be dropped.

Every refusal carries `Retry-After` and is counted in `nbar_refusals{reason}`. Refusals are
answered after `REFUSAL_HOLD_S` (shutdown's at once, and any past `HELD_MAX` held together): a
client that retries at once, in a loop, then costs the server a few refusals per second instead
of a core.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from typing import Any

from service.admission import HELD_MAX, REFUSAL_HOLD_S, Refusal
from service.body import INLINE_BYTES
from service.http.body_limit import send_json
from service.http.metrics import Metrics
from service.http.protocol import OVER_LIMIT
from service.pool import ShuttingDown, WorkerPool

__all__ = ["Door", "POOLED", "SHUTTING_DOWN", "hold", "refuse"]

#: The endpoints whose work runs in the pool (each POST is admitted by its expected wait).
POOLED = frozenset({"/v1/plan", "/v1/refine", "/v1/topology", "/v1/plot"})
#: The answer while the service shuts down.
SHUTTING_DOWN = Refusal("shutdown", "the service is shutting down; retry on another replica", 5)


#: Refusals being held now (this process).
_held = 0


async def hold(refusal: Refusal) -> None:
    """Wait `REFUSAL_HOLD_S` before `refusal` is answered, unless it is shutdown's or `HELD_MAX`
    others are held already."""
    global _held
    if refusal.reason == SHUTTING_DOWN.reason or _held >= HELD_MAX:
        return
    _held += 1
    try:
        await asyncio.sleep(REFUSAL_HOLD_S)
    finally:
        _held -= 1


async def refuse(send: Any, refusal: Refusal, metrics: Metrics, close: bool = False) -> None:
    """Answer `refusal` (503 with Retry-After) after the hold, and count it."""
    metrics.refusals.labels(refusal.reason).inc()
    await hold(refusal)
    headers = [(b"retry-after", str(refusal.retry_after_s).encode())] + ([(b"connection", b"close")] if close else [])
    await send_json(send, 503, {"detail": refusal.detail}, headers)


def _large_body(scope: dict) -> bool:
    """Whether the request's body is larger than the server parses itself (or of unknown size):
    refused, its connection is closed rather than the body read to the end and dropped."""
    headers = dict(scope.get("headers") or [])
    length = headers.get(b"content-length")
    return length is None or not length.isdigit() or int(length) > INLINE_BYTES


class Door:
    def __init__(self, app: Any, pool: Callable[[], WorkerPool | None], metrics: Metrics, timeout_s: float,
                 max_connections: int) -> None:
        self.app, self.pool, self.metrics, self.timeout_s = app, pool, metrics, timeout_s
        self.max_connections = max_connections

    def _refusal(self, scope: dict) -> tuple[Refusal | None, bool]:
        """Why `scope` is refused here (None: let it in), and whether its connection closes."""
        pool = self.pool()
        if scope.get(OVER_LIMIT):
            wait = 0.0 if pool is None else pool.expected_wait()
            return Refusal("connections", f"more than {self.max_connections} connections are open "
                                          "(NBAR_MAX_CONNECTIONS); retry shortly", max(1, math.ceil(wait))), True
        if pool is None or scope["method"] != "POST" or scope["path"] not in POOLED:
            return None, False
        try:
            refusal = pool.refusal(self.timeout_s)
        except ShuttingDown:
            refusal = SHUTTING_DOWN
        return refusal, refusal is not None and _large_body(scope)

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] == "http":
            refusal, close = self._refusal(scope)
            if refusal is not None:
                return await refuse(send, refusal, self.metrics, close)
        await self.app(scope, receive, send)
