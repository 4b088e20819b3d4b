"""ASGI middleware: a request body past `max_bytes` is refused with 413 before the app parses it
(by Content-Length, or counted while a chunked body streams), and a body that trickles in slower
than `read_timeout_s` per chunk is answered 408."""

from __future__ import annotations

import asyncio
from typing import Any

import orjson


async def send_json(send: Any, status: int, body: dict, headers: list | None = None) -> None:
    """Answer `status` with the JSON `body` straight from ASGI (no app involved)."""
    data = orjson.dumps(body)
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(data)).encode())]
                + (headers or [])})
    await send({"type": "http.response.body", "body": data})


class BodyLimit:
    def __init__(self, app: Any, max_bytes: int, read_timeout_s: float = 30.0) -> None:
        self.app, self.max_bytes, self.read_timeout_s = app, max_bytes, read_timeout_s

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        too_big = {"detail": f"request body larger than {self.max_bytes} bytes (NBAR_MAX_BODY_BYTES)"}
        length = dict(scope.get("headers") or []).get(b"content-length")
        if length is not None and length.isdigit() and int(length) > self.max_bytes:
            return await send_json(send, 413, too_big)
        seen = 0
        refused = False  # once we answered, the app's own answer is dropped

        async def limited() -> dict:
            nonlocal seen, refused
            if refused:
                return {"type": "http.disconnect"}
            try:
                message = await asyncio.wait_for(receive(), self.read_timeout_s)
            except TimeoutError:
                refused = True
                await send_json(send, 408, {"detail": f"the request body stalled for {self.read_timeout_s:g} s"})
                return {"type": "http.disconnect"}
            seen += len(message.get("body", b""))
            if seen > self.max_bytes and not refused:
                refused = True
                await send_json(send, 413, too_big)
                return {"type": "http.disconnect"}
            return message

        async def guarded(message: dict) -> None:
            if not refused:
                await send(message)

        await self.app(scope, limited, guarded)
