"""Adaptive sampling of one smooth segment, and assembly of segments into an unwrapped path.

A segment is a map t in [0, 1] -> link angles; bad intervals (an angle changes by more than
`max_step`) are split into several equal parts at once, and each round evaluates and measures
only the new samples, so the cost stays proportional to the output.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ._geometry import TWO_PI, wrap
from .errors import ConstructionError, WorkLimitError

Segment = Callable[[np.ndarray], np.ndarray]
"""evaluate(t (K,)) -> link angles (K, n), on any 2 pi branch."""

#: Samples are spaced to this fraction of `max_step`, leaving room for rounding.
SAFETY = 0.9
MAX_ROUNDS = 80
MIN_WIDTH = 1e-15
MAX_PARTS = 64


@dataclass
class Sampling:
    """How densely a path is sampled: `max_step` (rad), and at most `max_samples` samples over
    all its segments (None: no limit); `used` counts the samples drawn so far."""

    max_step: float
    max_samples: int | None = None
    used: int = 0

    def charge(self, rows: int) -> None:
        """Count `rows` new samples; raise `WorkLimitError` past `max_samples`."""
        self.used += rows
        if self.max_samples is not None and self.used > self.max_samples:
            raise WorkLimitError(
                f"the path needs more than {self.max_samples} samples at max_step = {self.max_step:g} rad "
                f"(at least {self.used} when the planner stopped): raise `max_step` or ask for fewer links",
                "max_step", self.max_samples, self.used)


class _Rows:
    """Growable store of sample rows `(count, n)`, addressed by row id."""

    def __init__(self, first: np.ndarray) -> None:
        self.data = np.array(first, dtype=float)
        self.count = first.shape[0]

    def add(self, rows: np.ndarray) -> np.ndarray:
        need = self.count + rows.shape[0]
        if need > self.data.shape[0]:
            grown = np.empty((max(need, 2 * self.data.shape[0]), self.data.shape[1]))
            grown[: self.count] = self.data[: self.count]
            self.data = grown
        self.data[self.count : need] = rows
        ids = np.arange(self.count, need)
        self.count = need
        return ids


def _steps(rows: np.ndarray) -> np.ndarray:
    """Largest wrapped angle change between consecutive rows: `(K-1,)` for `(K, n)`."""
    return np.abs(wrap(np.diff(rows, axis=0))).max(axis=1)


def sample_segment(evaluate: Segment, sampling: Sampling) -> np.ndarray:
    """Samples `(K, n)` of a segment, `K >= 2`, with every angle step at most `sampling.max_step`.

    Raises `ConstructionError` if an interval cannot be refined (a jump: the segment is not
    continuous), so a discontinuous segment never becomes a path, and `WorkLimitError` past
    `sampling.max_samples` (before evaluating the samples over the limit).
    """
    target = SAFETY * sampling.max_step
    ends = evaluate(np.array([0.0, 1.0]))
    count = max(int(np.ceil(_steps(ends)[0] / target)) + 1, 2)
    sampling.charge(count)
    t0 = np.linspace(0.0, 1.0, count)
    store = _Rows(evaluate(t0) if count > 2 else ends)
    # intervals: left parameter, left row, right row, largest step
    left_t = t0[:-1]
    right_t = t0[1:]
    left_id = np.arange(count - 1)
    right_id = np.arange(1, count)
    step = _steps(store.data[:count])
    for _ in range(MAX_ROUNDS):
        bad = np.flatnonzero(step > target)
        if bad.size == 0:
            order = np.argsort(left_t, kind="stable")
            ids = np.concatenate([left_id[order], right_id[order][-1:]])
            return store.data[ids]
        width = right_t[bad] - left_t[bad]
        if width.min() < MIN_WIDTH:
            raise ConstructionError(
                f"segment is discontinuous near t = {left_t[bad][np.argmin(width)]:.17g} "
                f"(a step of {step[bad].max():.3g} rad cannot be refined)"
            )
        parts = np.minimum(np.ceil(step[bad] / target), MAX_PARTS).astype(int)
        # sub-interval k of bad interval b spans [k, k+1] / parts[b]
        owner = np.repeat(np.arange(bad.size), parts)
        first = np.cumsum(parts) - parts
        k = np.arange(owner.size) - first[owner]
        inner = k > 0  # sub-intervals that start at a new sample
        sampling.charge(int(inner.sum()))
        new_t = left_t[bad][owner[inner]] + width[owner[inner]] * k[inner] / parts[owner[inner]]
        new_id = store.add(evaluate(new_t))
        sub_left_id = np.empty(owner.size, dtype=int)
        sub_left_id[~inner] = left_id[bad]
        sub_left_id[inner] = new_id
        sub_right_id = np.empty(owner.size, dtype=int)
        sub_right_id[:-1] = sub_left_id[1:]
        last = first + parts - 1
        sub_right_id[last] = right_id[bad]
        sub_left_t = left_t[bad][owner] + width[owner] * k / parts[owner]
        sub_right_t = np.where(k == parts[owner] - 1, right_t[bad][owner],
                               left_t[bad][owner] + width[owner] * (k + 1) / parts[owner])
        d = store.data[sub_right_id] - store.data[sub_left_id]
        sub_step = np.abs(wrap(d)).max(axis=1)
        keep = np.ones(step.size, dtype=bool)
        keep[bad] = False
        left_t = np.concatenate([left_t[keep], sub_left_t])
        right_t = np.concatenate([right_t[keep], sub_right_t])
        left_id = np.concatenate([left_id[keep], sub_left_id])
        right_id = np.concatenate([right_id[keep], sub_right_id])
        step = np.concatenate([step[keep], sub_step])
    raise ConstructionError("segment sampling did not converge")


def assemble(start: np.ndarray, goal: np.ndarray, segments: list[np.ndarray]) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Join segments into one path `(K, n)` that begins at `start` and ends at `goal` (mod 2 pi).

    Consecutive segments share their junction sample (kept once). The first sample is
    replaced by `start` as given, angles are unwrapped from it (every step is below pi), and
    the last sample is replaced by `goal` on the branch that continues the path. Returns the
    path and each segment's inclusive sample range `(first, last)`.
    """
    ranges = []
    first = 0
    for seg in segments:
        last = first + seg.shape[0] - 1
        ranges.append((first, last))
        first = last
    path = np.concatenate([segments[0]] + [seg[1:] for seg in segments[1:]], axis=0)
    path[0] = start
    jumps = np.diff(path, axis=0)
    turns = np.rint(jumps / TWO_PI)
    np.cumsum(turns, axis=0, out=turns)
    path[1:] -= TWO_PI * turns
    path[-1] = goal + TWO_PI * np.rint((path[-1] - goal) / TWO_PI)
    return path, ranges
