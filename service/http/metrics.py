"""Metrics with prometheus_client, in a registry of the app's own: a request counter by method,
route and status and a latency histogram by method and route (labels bounded: methods outside
the HTTP set and paths that match no route each share one label value); refusals by reason
(wait, queue, connections, shutdown); the pool's state read when scraped (capacity, in flight,
queued, expected wait, workers alive, admissions by kind, the queue-wait histogram, work dropped
for departed clients, timeouts, worker deaths); and refinements that fell back.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from prometheus_client import CollectorRegistry, Counter, Histogram, generate_latest
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily, HistogramMetricFamily
from prometheus_client.exposition import CONTENT_TYPE_LATEST

from service.pool import WAIT_BUCKETS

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

        self.fallbacks = Counter("nbar_refine_fallbacks", "Refinements answered with the input path.",
                                 registry=self.registry)
        self.refusals = Counter("nbar_refusals", "Requests refused before they were admitted (503 with Retry-After).",
                                ("reason",), registry=self.registry)

    def watch_pool(self, pool: Callable[[], object]) -> None:
        """Report the pool that `pool()` gives (or nothing while it gives None) at every scrape."""
        self.registry.register(_PoolCollector(pool))

    def observe(self, method: str, route: str | None, status: int, seconds: float) -> None:
        method = method if method in METHODS else "other"
        route = route or "unmatched"
        self.requests.labels(method, route, str(status)).inc()
        self.latency.labels(method, route).observe(seconds)

    def render(self) -> bytes:
        return generate_latest(self.registry)


class _PoolCollector:
    """The worker pool's gauges and counters, read when scraped."""

    def __init__(self, pool: Callable[[], Any]) -> None:
        self.pool = pool

    def collect(self):  # prometheus_client's collector protocol
        pool = self.pool()
        if pool is None:
            return
        yield GaugeMetricFamily("nbar_pool_capacity", "Jobs that may run or wait.", value=pool.capacity)
        yield GaugeMetricFamily("nbar_pool_in_flight", "Jobs running or waiting.", value=pool.in_flight)
        yield GaugeMetricFamily("nbar_pool_queued", "Jobs waiting for a worker.", value=len(pool.waiting))
        yield GaugeMetricFamily("nbar_pool_expected_wait_seconds", "Expected wait of a job admitted now.",
                                value=pool.expected_wait())
        yield GaugeMetricFamily("nbar_pool_workers_alive", "Worker processes alive.", value=pool.alive_workers())
        admitted = CounterMetricFamily("nbar_admissions", "Jobs admitted, by kind.", labels=("kind",))
        for kind, count in sorted(pool.admitted.items()):
            admitted.add_metric((kind,), count)
        yield admitted
        dropped = CounterMetricFamily("nbar_dropped", "Jobs dropped because their client left: still queued (never "
                                                      "run) or already handed to a worker (called off).", labels=("stage",))
        for stage in ("queued", "running"):
            dropped.add_metric((stage,), pool.stats[f"dropped_{stage}"])
        yield dropped
        waits = pool.waits
        buckets, seen = [], 0
        for bound, count in zip(WAIT_BUCKETS, waits.counts):
            seen += count
            buckets.append(("+Inf" if bound == float("inf") else repr(bound), seen))
        yield HistogramMetricFamily("nbar_queue_wait_seconds", "Seconds from admission to a worker starting the job.",
                                    buckets=buckets, sum_value=waits.total)
        for name, doc in (("timeouts", "Jobs stopped at the request time limit (worker replaced)."),
                          ("worker_deaths", "Jobs whose worker process died (worker replaced)."),
                          ("pool_restarts", "Times the whole pool was replaced after it broke.")):
            yield CounterMetricFamily(f"nbar_pool_{name}", doc, value=pool.stats[name])
