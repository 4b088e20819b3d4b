"""Admission by expected wait: what a request costs a worker, learnt from the work the workers
have done, and whether a new request may wait behind the work already admitted.

A request's cost is `Cost(kind, units)`: its kind (an endpoint, with or without obstacles, a
single loop or a linkage) and its size in that kind's units (links; knots x links for a
refinement). `CostModel` keeps, per kind, the seconds a worker took per unit (an exponentially
weighted mean of the last runs, started from `PRIOR_S_PER_UNIT`), so the work ahead of a new
request is the sum of the estimates of every request admitted and not yet finished. The rule,
stated once in `Admission.refusal`: a request is admitted while that work, shared by the
workers, would let it start within the wait bound (`NBAR_MAX_WAIT_S`, never more than the
request's time limit) and fewer than `NBAR_QUEUE` requests wait; else it is refused with a
`Retry-After` of the seconds the work ahead needs to drain to the bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Admission", "BYTES_PER_LINK", "Cost", "CostModel", "HELD_MAX", "PRIOR_S_PER_UNIT", "REFUSAL_HOLD_S", "Refusal"]

#: Seconds a worker takes per unit of a kind before any has run (then measured); a kind not
#: listed starts from its endpoint's ("plot:obstacles" from "plot"), else `DEFAULT_S_PER_UNIT`.
PRIOR_S_PER_UNIT = {"plan": 2e-4, "plan:obstacles": 0.05, "plan:linkage": 1e-3, "refine": 2e-5,
                    "refine:obstacles": 1e-4, "refine:linkage": 1e-4, "refine:large": 2e-3, "topology": 2e-5,
                    "plot": 0.02, "job": 0.01}
DEFAULT_S_PER_UNIT = 0.01
#: Request-body bytes per link, for a large body that the main process does not parse.
BYTES_PER_LINK = 60
#: Weight of the newest run in the per-kind mean.
SMOOTHING = 0.2
#: The longest Retry-After given (seconds).
MAX_RETRY_AFTER_S = 60
#: Seconds a refusal is held before it is answered, so that a client retrying at once in a loop
#: costs the server a few refusals per second; at most `HELD_MAX` at a time (each holds a
#: connection), the others answered at once.
REFUSAL_HOLD_S = 0.5
HELD_MAX = 1000


@dataclass(frozen=True)
class Cost:
    """A request's kind and size (`units`, at least 1)."""

    kind: str
    units: float = 1.0


class CostModel:
    """Seconds per unit of each kind, measured: `estimate(cost)` before a run, `observe(cost,
    seconds)` after it."""

    def __init__(self) -> None:
        self.per_unit: dict[str, float] = {}

    def rate(self, kind: str) -> float:
        return self.per_unit.get(kind, PRIOR_S_PER_UNIT.get(kind, PRIOR_S_PER_UNIT.get(kind.split(":")[0],
                                                                                       DEFAULT_S_PER_UNIT)))

    def estimate(self, cost: Cost) -> float:
        """Seconds of a worker that `cost` is expected to take."""
        return self.rate(cost.kind) * max(cost.units, 1.0)

    def observe(self, cost: Cost, seconds: float) -> None:
        """A run of `cost` took `seconds` of a worker."""
        if not math.isfinite(seconds) or seconds < 0:
            return
        measured = seconds / max(cost.units, 1.0)
        known = self.per_unit.get(cost.kind)
        self.per_unit[cost.kind] = measured if known is None else (1 - SMOOTHING) * known + SMOOTHING * measured


@dataclass(frozen=True)
class Refusal:
    """Why a request was not admitted (`reason`: "wait", "queue", "connections" or "shutdown"),
    what to tell the client (`detail`) and when to come back (`retry_after_s`, whole seconds)."""

    reason: str
    detail: str
    retry_after_s: int


class Admission:
    """The wait bound of a pool with `workers` workers: at most `max_wait_s` of expected wait and
    `queue` requests waiting."""

    def __init__(self, workers: int, queue: int, max_wait_s: float) -> None:
        self.workers, self.queue, self.max_wait_s = workers, queue, max_wait_s

    def expected_wait(self, ahead_s: float) -> float:
        """Seconds until a request admitted now would start, behind `ahead_s` of work."""
        return ahead_s / self.workers

    def retry_after(self, ahead_s: float, bound_s: float) -> int:
        """Whole seconds until `ahead_s` of work has drained to what `bound_s` admits."""
        return int(min(MAX_RETRY_AFTER_S, max(1, math.ceil(self.expected_wait(ahead_s) - bound_s))))

    def refusal(self, ahead_s: float, waiting: int, time_limit_s: float) -> Refusal | None:
        """None when a request may wait behind `ahead_s` seconds of work and `waiting` requests,
        within a time limit of `time_limit_s`; else why not."""
        bound = min(self.max_wait_s, time_limit_s)
        wait = self.expected_wait(ahead_s)
        if wait > bound:
            return Refusal("wait", f"the work ahead would keep this request waiting about {wait:.1f} s, more than "
                                   f"the {bound:g} s allowed (NBAR_MAX_WAIT_S); retry shortly",
                           self.retry_after(ahead_s, bound))
        if waiting >= self.queue:
            return Refusal("queue", f"{waiting} requests are waiting for a worker, the most allowed (NBAR_QUEUE); "
                                    "retry shortly", self.retry_after(ahead_s, 0.0))
        return None
