"""ASGI middleware: 413 for a request body past `max_bytes`, by Content-Length or counted while
it streams."""

from __future__ import annotations

from typing import Any

import orjson


async def send_json(send: Any, status: int, body: dict, headers: list | None = None) -> None:
    """Answer `status` with the JSON `body` straight from ASGI (no app involved)."""
    data = orjson.dumps(body)
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(data)).encode())]
                + (headers or [])})
    await send({"type": "http.response.body", "body": data})


class _TooLarge(Exception):
    pass


class BodyLimit:
    """413 for a body past `max_bytes` (by Content-Length, or counted while it streams)."""

    def __init__(self, app: Any, max_bytes: int) -> None:
        self.app, self.max_bytes = app, max_bytes

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        length = dict(scope.get("headers") or []).get(b"content-length")
        too_big = {"detail": f"request body larger than {self.max_bytes} bytes (NBAR_MAX_BODY_BYTES)"}
        if length is not None and int(length) > self.max_bytes:
            return await send_json(send, 413, too_big)
        seen = 0

        async def limited() -> dict:
            nonlocal seen
            message = await receive()
            seen += len(message.get("body", b""))
            if seen > self.max_bytes:
                raise _TooLarge()
            return message

        try:
            await self.app(scope, limited, send)
        except _TooLarge:
            await send_json(send, 413, too_big)
