"""Request ids, structured (JSON) logs, request count and latency metrics in Prometheus text
format, and the request body size limit, as plain ASGI middleware."""

from __future__ import annotations

import json
import logging
import time
import uuid
from collections import defaultdict

log = logging.getLogger("nbar.service")

BUCKETS = (0.001, 0.005, 0.01, 0.05, 0.1, 0.5, 1.0, 5.0, 30.0, float("inf"))


class JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        data = {"time": self.formatTime(record), "level": record.levelname, "message": record.getMessage()}
        data.update(getattr(record, "fields", {}))
        return json.dumps(data)


def configure_logging(level: str) -> None:
    handler = logging.StreamHandler()
    handler.setFormatter(JsonFormatter())
    log.handlers[:] = [handler]
    log.setLevel(level.upper())
    log.propagate = False


class Metrics:
    """Counters and latency histograms keyed by (method, route, status)."""

    def __init__(self) -> None:
        self.count: dict[tuple, int] = defaultdict(int)
        self.buckets: dict[tuple, list[int]] = defaultdict(lambda: [0] * len(BUCKETS))
        self.total: dict[tuple, float] = defaultdict(float)

    def observe(self, method: str, route: str, status: int, seconds: float) -> None:
        key = (method, route, str(status))
        self.count[key] += 1
        self.total[(method, route)] += seconds
        hist = self.buckets[(method, route)]
        for i, edge in enumerate(BUCKETS):
            if seconds <= edge:
                hist[i] += 1

    def render(self) -> str:
        out = ["# HELP nbar_requests_total Requests answered.", "# TYPE nbar_requests_total counter"]
        for (m, r, s), c in sorted(self.count.items()):
            out.append(f'nbar_requests_total{{method="{m}",route="{r}",status="{s}"}} {c}')
        out += ["# HELP nbar_request_seconds Request latency.", "# TYPE nbar_request_seconds histogram"]
        for (m, r), hist in sorted(self.buckets.items()):
            for edge, c in zip(BUCKETS, hist):
                le = "+Inf" if edge == float("inf") else f"{edge:g}"
                out.append(f'nbar_request_seconds_bucket{{method="{m}",route="{r}",le="{le}"}} {c}')
            out.append(f'nbar_request_seconds_sum{{method="{m}",route="{r}"}} {self.total[(m, r)]:.6f}')
            out.append(f'nbar_request_seconds_count{{method="{m}",route="{r}"}} {hist[-1]}')
        return "\n".join(out) + "\n"


async def _send_json(send, status: int, body: dict, headers: list | None = None) -> None:
    data = json.dumps(body).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(data)).encode())]
                + (headers or [])})
    await send({"type": "http.response.body", "body": data})


class BodyLimit:
    """413 for a body past `max_bytes` (by Content-Length, or counted while it streams)."""

    def __init__(self, app, max_bytes: int) -> None:
        self.app, self.max_bytes = app, max_bytes

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        length = dict(scope.get("headers") or []).get(b"content-length")
        too_big = {"detail": f"request body larger than {self.max_bytes} bytes (NBAR_MAX_BODY_BYTES)"}
        if length is not None and int(length) > self.max_bytes:
            return await _send_json(send, 413, too_big)
        seen = 0

        async def limited():
            nonlocal seen
            message = await receive()
            seen += len(message.get("body", b""))
            if seen > self.max_bytes:
                raise _TooLarge()
            return message

        try:
            await self.app(scope, limited, send)
        except _TooLarge:
            await _send_json(send, 413, too_big)


class _TooLarge(Exception):
    pass


class RequestLog:
    """Adds `X-Request-ID` (kept from the request when given), logs each request as JSON and
    records it in `metrics` under its route template."""

    def __init__(self, app, metrics: Metrics) -> None:
        self.app, self.metrics = app, metrics

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = dict(scope.get("headers") or [])
        rid = headers.get(b"x-request-id", b"").decode() or uuid.uuid4().hex
        began = time.perf_counter()
        status = 500

        async def tagged(message):
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
                message.setdefault("headers", [])
                message["headers"] = list(message["headers"]) + [(b"x-request-id", rid.encode())]
            await send(message)

        try:
            await self.app(scope, receive, tagged)
        finally:
            seconds = time.perf_counter() - began
            route = scope.get("route")
            path = getattr(route, "path", None) or "unmatched"
            self.metrics.observe(scope["method"], path, status, seconds)
            log.info("request", extra={"fields": {"request_id": rid, "method": scope["method"], "path": scope["path"],
                                                   "status": status, "ms": round(seconds * 1e3, 3)}})
