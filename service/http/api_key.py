"""ASGI middleware: the API key, checked on /v1 before the body is read (an unauthenticated
client cannot make the service parse anything), compared in constant time."""

from __future__ import annotations

import hmac
from typing import Any

from service.http.body_limit import send_json

PROTECTED = "/v1/"


class ApiKey:
    """401 with `WWW-Authenticate: Bearer` for /v1 requests without `Authorization: Bearer <key>`
    (when a key is set)."""

    def __init__(self, app: Any, key: str | None) -> None:
        self.app = app
        self.expected = f"Bearer {key}".encode() if key else None

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if self.expected is None or scope["type"] != "http" or not scope["path"].startswith(PROTECTED) \
                or scope.get("method") == "OPTIONS":
            return await self.app(scope, receive, send)
        given = dict(scope.get("headers") or []).get(b"authorization", b"")
        if hmac.compare_digest(given, self.expected):
            return await self.app(scope, receive, send)
        await send_json(send, 401, {"detail": "missing or wrong API key: send 'Authorization: Bearer <NBAR_API_KEY>'"},
                        [(b"www-authenticate", b"Bearer")])
