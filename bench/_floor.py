"""The trigonometric floor the benchmarks compare against: the time to evaluate cos and sin of
an array of a given shape once, measured in the same run (so a ratio to it is comparable across
machines). Every sample a planner returns or a check certifies needs its links' directions at
least once."""

from __future__ import annotations

import time

import numpy as np


def trig_floor(shape: tuple[int, int]) -> float:
    """Seconds, best of 3, to evaluate `np.cos` and `np.sin` of a random `(K, n)` array."""
    x = np.random.default_rng(0).uniform(-3, 3, shape)
    best = float("inf")
    for _ in range(3):
        began = time.perf_counter()
        np.cos(x)
        np.sin(x)
        best = min(best, time.perf_counter() - began)
    return best
