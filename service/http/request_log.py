"""ASGI middleware: a request id on every request (`X-Request-ID`, kept from the client when it
sends a well-formed one, and in `request.state.request_id`), one JSON log line per request, its
metrics under its route template, and a JSON 500 with the request id for any exception that
escapes the app.
"""

from __future__ import annotations

import re
import time
import uuid
from typing import Any

from service.http.body_limit import send_json
from service.http.metrics import Metrics
from service.logs import log

#: A client's X-Request-ID is kept when it is 1-128 of these characters; otherwise a new id is made.
_REQUEST_ID = re.compile(rb"[A-Za-z0-9._:-]{1,128}")


def request_id_of(headers: dict) -> str:
    given = headers.get(b"x-request-id", b"")
    return given.decode("ascii") if _REQUEST_ID.fullmatch(given) else uuid.uuid4().hex


class RequestLog:
    def __init__(self, app: Any, metrics: Metrics) -> None:
        self.app, self.metrics = app, metrics

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = dict(scope.get("headers") or [])
        rid = request_id_of(headers)
        scope.setdefault("state", {})["request_id"] = rid
        began = time.perf_counter()
        status = 500
        started = False

        async def tagged(message: dict) -> None:
            nonlocal status, started
            if message["type"] == "http.response.start":
                status, started = message["status"], True
                message["headers"] = list(message.get("headers", [])) + [(b"x-request-id", rid.encode("ascii"))]
            await send(message)

        try:
            await self.app(scope, receive, tagged)
        except Exception:
            log.exception("unhandled error", extra={"fields": {"request_id": rid, "path": scope["path"]}})
            if not started:
                await send_json(tagged, 500, {"detail": "internal error", "request_id": rid})
        finally:
            seconds = time.perf_counter() - began
            route = getattr(scope.get("route"), "path", None)
            self.metrics.observe(scope["method"], route, status, seconds)
            log.info("request", extra={"fields": {"request_id": rid, "method": scope["method"], "path": scope["path"],
                                                   "status": status, "ms": round(seconds * 1e3, 3)}})
