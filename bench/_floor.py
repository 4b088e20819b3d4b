"""Timing helpers of the benchmarks: the best of repeated runs, and the trigonometric floor they
compare against (the time to evaluate cos and sin of an array of a given shape once, measured in
the same run, so a ratio to it is comparable across machines; every sample a planner returns or
a check certifies needs its links' directions at least once)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def best_of(work: Callable[[], object], repeats: int) -> float:
    """Seconds of the fastest of `repeats` calls of `work()`."""
    best = float("inf")
    for _ in range(repeats):
        began = time.perf_counter()
        work()
        best = min(best, time.perf_counter() - began)
    return best


def trig_floor(shape: tuple[int, int]) -> float:
    """Seconds, best of 3, to evaluate `np.cos` and `np.sin` of a random `(K, n)` array."""
    x = np.random.default_rng(0).uniform(-3, 3, shape)
    return best_of(lambda: (np.cos(x), np.sin(x)), 3)
