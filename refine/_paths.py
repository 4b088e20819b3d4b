"""Paths as curves: the largest step between rows, arc length, its normalised parameter and
arc-length resampling.

(Whether a path is a valid motion is the planner's contract, `planner.check_path`.)
"""

from __future__ import annotations

import numpy as np

#: Rows of `path` differenced at a time in `arc_length` (its temporaries stay in cache).
_ROWS = 1 << 16


def largest_steps(path: np.ndarray) -> np.ndarray:
    """Largest change of any angle between consecutive rows of `path (K, n)`: `(K-1,)`."""
    return np.abs(path[1:] - path[:-1]).max(axis=1)


def arc_length(path: np.ndarray) -> np.ndarray:
    """Cumulative arc length `(K,)` of `path (K, n)` in angle space, from 0."""
    seg = np.empty(path.shape[0] - 1)
    step = max(1, _ROWS // max(path.shape[1], 1))
    for lo in range(0, seg.size, step):
        hi = min(seg.size, lo + step)
        d = path[lo + 1 : hi + 1] - path[lo:hi]
        np.sqrt(np.einsum("kn,kn->k", d, d), out=seg[lo:hi])
    return np.concatenate([[0.0], np.cumsum(seg)])


def arc_parameter(path: object) -> np.ndarray:
    """Arc length of `path (K, n)` normalised to [0, 1] `(K,)` (evenly spaced if it does not move)."""
    arr = np.asarray(path, dtype=float)
    s = arc_length(arr)
    return s / s[-1] if s[-1] > 0 else np.linspace(0.0, 1.0, arr.shape[0])


def resample(path: np.ndarray, count: int) -> np.ndarray:
    """`count` samples `(count, n)` of `path` equally spaced by arc length (ends kept exactly)."""
    s = arc_length(path)
    if s[-1] == 0.0:
        return np.repeat(path[:1], count, axis=0)
    target = np.linspace(0.0, s[-1], count)
    # one search for every column: sample i lies on segment [j, j + 1] at fraction w
    j = np.clip(np.searchsorted(s, target, side="right") - 1, 0, len(s) - 2)
    seg = s[j + 1] - s[j]
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.where(seg > 0, (target - s[j]) / seg, 0.0)
    out = path[j] + w[:, None] * (path[j + 1] - path[j])
    out[0], out[-1] = path[0], path[-1]
    return out
