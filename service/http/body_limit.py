"""ASGI middleware: a request body past `max_bytes` is refused with 413 before the app parses it
(by Content-Length, or counted while a chunked body streams), and a body that trickles in slower
than `read_timeout_s` per chunk is answered 408.

The stall timer covers the request body only. Once its last chunk has arrived, `receive()`
passes straight through: a streamed answer (a batch's ndjson, a spooled CSV or npy) listens on
it for the client's disconnect for as long as the client takes to read, minutes for a slow one.
"""

from __future__ import annotations

import asyncio
from typing import Any

import orjson

#: A body cut short leaves the connection unusable: answer and close it.
CLOSE = [(b"connection", b"close")]
#: Where a batch's items may stream as ndjson (up to `max_stream_bytes`).
STREAM_PATH = "/v1/jobs"


async def send_json(send: Any, status: int, body: dict, headers: list | None = None) -> None:
    """Answer `status` with the JSON `body` straight from ASGI (no app involved)."""
    data = orjson.dumps(body)
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(data)).encode())]
                + (headers or [])})
    await send({"type": "http.response.body", "body": data})


class BodyLimit:
    def __init__(self, app: Any, max_bytes: int, read_timeout_s: float, max_stream_bytes: int) -> None:
        self.app, self.max_bytes, self.read_timeout_s = app, max_bytes, read_timeout_s
        self.max_stream_bytes = max_stream_bytes

    def _limit(self, scope: dict, headers: dict) -> tuple[int, str]:
        """The body cap of this request: a batch's items streamed as ndjson to POST /v1/jobs have
        `max_stream_bytes` (each line is capped by the router), every other body `max_bytes`."""
        streamed = (scope.get("method") == "POST" and scope.get("path") == STREAM_PATH
                    and headers.get(b"content-type", b"").split(b";")[0].strip() == b"application/x-ndjson")
        return (self.max_stream_bytes, "NBAR_MAX_BATCH_BYTES") if streamed else (self.max_bytes, "NBAR_MAX_BODY_BYTES")

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = dict(scope.get("headers") or [])
        limit, setting = self._limit(scope, headers)
        too_big = {"detail": f"request body larger than {limit} bytes ({setting})"}
        length = headers.get(b"content-length")
        if length is not None and length.isdigit() and int(length) > limit:
            return await send_json(send, 413, too_big)
        seen = 0
        refused = False  # once we answered, the app's own answer is dropped
        received = False  # the body's last chunk has arrived: no timer from then on

        async def limited() -> dict:
            nonlocal seen, refused, received
            if refused:
                return {"type": "http.disconnect"}
            if received:
                return await receive()
            try:
                message = await asyncio.wait_for(receive(), self.read_timeout_s)
            except TimeoutError:
                refused = True
                await send_json(send, 408, {"detail": f"the request body stalled for {self.read_timeout_s:g} s"}, CLOSE)
                return {"type": "http.disconnect"}
            received = message["type"] != "http.request" or not message.get("more_body", False)
            seen += len(message.get("body", b""))
            if seen > limit and not refused:
                refused = True
                await send_json(send, 413, too_big, CLOSE)
                return {"type": "http.disconnect"}
            return message

        async def guarded(message: dict) -> None:
            if not refused:
                await send(message)

        await self.app(scope, limited, guarded)
