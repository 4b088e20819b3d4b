"""Input paths: validation against the planner's contract, arc-length resampling, joint angles."""

from __future__ import annotations

import numpy as np

import planner
from planner._topology import classify, component_sign
from planner._validate import CLOSURE_TOL

from .errors import PathError


def check_path(lengths: np.ndarray, path: object, max_step: float, start=None, goal=None) -> np.ndarray:
    """Return `path` as a float array `(K, n)` after checking it is a valid motion.

    Every sample closes to the input tolerance (1e-6), no angle changes by more than
    `max_step` between samples, the base does not move, the component does not change (three
    long links) and, when given, the ends are `start` and `goal` (modulo 2 pi).
    """
    n = lengths.size
    try:
        arr = np.asarray(path, dtype=float)
    except (TypeError, ValueError) as exc:
        raise PathError(f"`path` must be a list of configurations: {exc}") from None
    if arr.ndim != 2 or arr.shape[1] != n or arr.shape[0] < 2:
        raise PathError(f"expected `path` of shape (K, {n}) with K >= 2, got {arr.shape}")
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        k, j = bad[0]
        raise PathError(f"`path[{k}][{j}]` is {arr[k, j]}: angles must be finite")
    res = planner.closure_residual(lengths, arr)
    k = int(np.argmax(res))
    if res[k] > CLOSURE_TOL:
        raise PathError(f"`path[{k}]` does not close: relative closure residual {res[k]:.3e} > {CLOSURE_TOL:.0e}")
    steps = np.abs(np.diff(arr, axis=0)).max(axis=1)
    k = int(np.argmax(steps))
    if steps[k] > max_step * (1 + 1e-9):
        raise PathError(
            f"`path` jumps by {steps[k]:.4g} rad between samples {k} and {k + 1}, more than "
            f"max_step = {max_step:g}: sample it more densely (angles must be unwrapped)"
        )
    moved = np.abs(arr[:, 0] - arr[0, 0]).max()
    if moved > 1e-9:
        raise PathError(f"the base angle `path[:, 0]` moves by {moved:.3e} rad: link 0 is fixed")
    topo = classify(lengths)
    if topo.kind == "two_components":
        comp = component_sign(lengths, topo.long_links, arr)
        if np.any(comp != comp[0]):
            k = int(np.flatnonzero(comp != comp[0])[0])
            raise PathError(f"`path` changes component at sample {k}: it is not a motion of the mechanism")
    for name, end, row in (("start", start, arr[0]), ("goal", goal, arr[-1])):
        if end is None:
            continue
        off = np.abs(planner.wrap(np.asarray(end, dtype=float) - row)).max()
        if off > 1e-9:
            raise PathError(f"`path` does not {'begin' if name == 'start' else 'end'} at `{name}`: off by {off:.3e} rad")
    return arr


def arc_length(path: np.ndarray) -> np.ndarray:
    """Cumulative arc length `(K,)` of `path (K, n)` in angle space, from 0."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def resample(path: np.ndarray, count: int) -> np.ndarray:
    """`count` samples `(count, n)` of `path` equally spaced by arc length (ends kept exactly)."""
    s = arc_length(path)
    if s[-1] == 0.0:
        return np.repeat(path[:1], count, axis=0)
    target = np.linspace(0.0, s[-1], count)
    out = np.empty((count, path.shape[1]))
    for j in range(path.shape[1]):
        out[:, j] = np.interp(target, s, path[:, j])
    out[0], out[-1] = path[0], path[-1]
    return out


def joint_angles(path: np.ndarray) -> np.ndarray:
    """Joint angles `(K, n)`: joint i between link i-1 and link i, `theta_i - theta_{i-1}`
    (joint 0 between link n-1 and the base), continuous along the path."""
    return path - np.roll(path, 1, axis=-1)
