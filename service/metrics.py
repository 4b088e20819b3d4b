"""Request metrics with prometheus_client: a counter by method, route and status and a latency
histogram by method and route, in a registry of the app's own. Labels are bounded: methods
outside the HTTP set and paths that match no route each share one label value.
"""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Histogram, generate_latest
from prometheus_client.exposition import CONTENT_TYPE_LATEST

METHODS = frozenset({"GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"})
BUCKETS = (0.001, 0.005, 0.01, 0.05, 0.1, 0.5, 1.0, 5.0, 30.0, float("inf"))
CONTENT_TYPE = CONTENT_TYPE_LATEST


class Metrics:
    """The app's metrics; `observe` one request, `render` the Prometheus text."""

    def __init__(self) -> None:
        self.registry = CollectorRegistry()
        self.requests = Counter("nbar_requests", "Requests answered.", ("method", "route", "status"),
                                registry=self.registry)
        self.latency = Histogram("nbar_request_seconds", "Request latency.", ("method", "route"),
                                 buckets=BUCKETS, registry=self.registry)

    def observe(self, method: str, route: str | None, status: int, seconds: float) -> None:
        method = method if method in METHODS else "other"
        route = route or "unmatched"
        self.requests.labels(method, route, str(status)).inc()
        self.latency.labels(method, route).observe(seconds)

    def render(self) -> bytes:
        return generate_latest(self.registry)
