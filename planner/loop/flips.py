"""Straight segments in one chart that flip many triangle signs at once.

From X to G in a chart: the triangles whose signs differ must each pass through a point of
their face (where they are degenerate). A point of D is built index by index, folding every
triangle that still needs a flip wherever the reach of the rest allows it (planner-math.md,
"batching flips"); the segment to it keeps the current signs, the flipped ones switch there.
Repeated until no sign differs; a flip the greedy point misses gets a point on its own face.
A differing sign whose face is empty is a certificate that no path exists.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import accumulate
from types import ModuleType

import numpy as np

from planner.core import kernels
from planner.errors import ConstructionError

from .chart import ANCHOR_SLACK, INTERVAL_TOL, Chart, Coordinates, Pick, anchor_outside, build_point, faces, infeasible, nearest_pick
from .sampling import Sampling, Segments, sample_lines, sample_segments

#: Legs of charts of at most this many links are found and sampled in calls of the compiled core;
#: wider rows go through the numpy flow, whose blocks of rows run on several threads (measured: the
#: same time at 1,000 links, the compiled sampling 1.7x slower at 10,000 and 1.3x faster at 20-100).
COMPILED_UP_TO = 1000
#: Folded diagonals are kept at least this fraction of the total length away from zero.
FOLD_FLOOR = 1e-6


@dataclass(frozen=True)
class Leg:
    """A straight segment `d_from -> d_to` (both `(m-1,)`) in a chart, signs `sigma (m-2,)` held.

    `flips`: triangle indices (0-based) whose sign switches at `d_to`.
    """

    d_from: np.ndarray
    d_to: np.ndarray
    sigma: np.ndarray
    flips: tuple[int, ...]


class EmptyFace(Exception):
    """Triangle `index` must flip but can never degenerate: no path (carries the index)."""

    def __init__(self, index: int) -> None:
        super().__init__(index)
        self.index = index


def resolve_signs(s_from: np.ndarray, s_to: np.ndarray) -> np.ndarray:
    """Signs to travel with: a degenerate (0) sign takes the other end's, both 0 give +1."""
    out = np.where(s_from != 0, s_from, s_to).astype(np.int8)
    out[out == 0] = 1
    return out


def _greedy_pick(need: np.ndarray, target: np.ndarray, fold_floor: float, tol: float) -> Pick:
    """pick() that folds every triangle in `need` where the rest allows, choosing the fold
    nearer the target diagonal; otherwise the target clamped. The tail fold (every later
    triangle straight) is taken when it flips more than folding this triangle would."""
    need_l = need.tolist()
    cum = [0, *accumulate(need_l)]  # cum[k] = need[0..k-1].sum()
    last = len(need_l)
    target_l = target.tolist()

    def pick(i: int, lo: float, hi: float, tri_lo: float, tri_hi: float,
             fut_lo: float, fut_hi: float, anchor: int) -> float:
        t = i - 1  # the triangle that d[i] closes
        tail = cum[min(anchor, last)] - cum[i]  # triangles i..anchor-1 fold at a future bound
        if tail > int(need_l[t]):
            for v in (fut_lo, fut_hi):
                if v > 0 and lo - tol <= v <= hi + tol and v >= fold_floor:
                    return v
        goal = min(max(target_l[i], lo), hi)
        if need_l[t]:
            folds = [v for v in (tri_lo, tri_hi) if lo - tol <= v <= hi + tol and v >= fold_floor]
            if folds:
                return min(folds, key=lambda v: abs(v - goal))
        return goal

    return pick


#: What `flip_legs` says when a triangle must flip and its face has no usable point.
VANISHING_FACE = "a triangle must flip but its face has only points with vanishing diagonals"


def _not_degenerate(t: int) -> ConstructionError:
    """The error for a face point of triangle `t` where that triangle is not degenerate."""
    return ConstructionError(f"face point of triangle {t} is not degenerate")


def _legs_through(points: list[np.ndarray], flips: list[np.ndarray], coords: Coordinates, sigma: np.ndarray) -> list[Leg]:
    """The legs from `coords.d_x` through `points` (each `(m-1,)`) to `coords.d_g`, the signs
    `sigma (m-2,)` held along each and the triangles `flips[k]` (bool `(m-2,)`) switched to the
    goal's at `points[k]` (`sigma` is changed)."""
    legs, here = [], coords.d_x
    for point, flipped in zip(points, flips, strict=True):
        legs.append(Leg(here, point, sigma.copy(), tuple(np.flatnonzero(flipped).tolist())))
        sigma[flipped] = coords.s_g[flipped]
        here = point
    legs.append(Leg(here, coords.d_g, sigma.copy(), ()))
    return legs


def _compiled_legs(core: ModuleType, chart: Chart, coords: Coordinates, sigma: np.ndarray, floor: float,
                   tol: float) -> list[Leg]:
    """`flip_legs` with its points found in one call of the compiled core (`flip_points`)."""
    m = chart.m
    points, flips = np.empty((max(m - 2, 1), m - 1)), np.zeros((max(m - 2, 1), m - 2), dtype=bool)
    status, count, index, lo, hi = core.flip_points(
        chart.kernel_arrays[0], np.ascontiguousarray(coords.d_g, dtype=float), np.ascontiguousarray(coords.s_x, dtype=np.int8),
        np.ascontiguousarray(coords.s_g, dtype=np.int8), floor, tol, INTERVAL_TOL, INTERVAL_TOL * float(chart.unit_lengths.sum()),
        ANCHOR_SLACK, points, flips.view(np.uint8))
    if status:
        raise (EmptyFace(index) if status == 1 else ConstructionError(VANISHING_FACE) if status == 2 else
               _not_degenerate(index) if status == 3 else infeasible(index, lo, hi) if status == 4 else
               anchor_outside(index, lo))
    return _legs_through(list(points[:count]), list(flips[:count]), coords, sigma)


def flip_legs(chart: Chart, coords: Coordinates) -> list[Leg]:
    """Legs from `(coords.d_x, coords.s_x)` to `(coords.d_g, coords.s_g)`; raises `EmptyFace`
    when no path exists."""
    s_x, d_g, s_g = coords.s_x, coords.d_g, coords.s_g
    L = chart.unit_lengths
    total = chart.total
    tol = INTERVAL_TOL * total * 10
    floor = FOLD_FLOOR * total
    sigma = resolve_signs(s_x, s_g)
    core = kernels()
    if core is not None and chart.link_lengths.size <= COMPILED_UP_TO:
        return _compiled_legs(core, chart, coords, sigma, floor, tol)
    need = (s_x != 0) & (s_g != 0) & (s_x != s_g)
    points: list[np.ndarray] = []
    flips: list[np.ndarray] = []
    while need.any():
        point = build_point(L, _greedy_pick(need, d_g, floor, tol), floor=floor)
        flipped = need & chart.degenerate(point)
        if not flipped.any():
            width, x, y = faces(L, floor)
            ok = np.flatnonzero(need & (width >= 0))
            if ok.size == 0:
                width0, _, _ = faces(L, 0.0)
                bad = np.flatnonzero(need & (width0 < 0))
                if bad.size:
                    raise EmptyFace(int(bad[0]))
                raise ConstructionError(VANISHING_FACE)
            t = int(ok[0])
            point = build_point(L, nearest_pick(d_g), anchors={t: float(x[t]), t + 1: float(y[t])}, floor=floor)
            flipped = need & chart.degenerate(point)
            if not flipped[t]:
                raise _not_degenerate(t)
        points.append(point)
        flips.append(flipped)
        need &= ~flipped
    return _legs_through(points, flips, coords, sigma)


def leg_segments(chart: Chart, legs: list[Leg]) -> Segments:
    """evaluate(which, u) for legs: link angles `(K, n)` along the straight lines in D.

    The line parameter is `t = 3u^2 - 2u^3`: ends of legs are often degenerate triangles,
    where angles grow like sqrt(t); in u they are smooth.
    """
    d_from = np.stack([leg.d_from for leg in legs])
    delta = np.stack([leg.d_to for leg in legs]) - d_from
    sigma = np.stack([leg.sigma for leg in legs])

    def evaluate(which: np.ndarray, u: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        return chart.line_angles(d_from, delta, sigma, which, u * u * (3.0 - 2.0 * u), out)

    return evaluate


def sample_legs(chart: Chart, legs: list[Leg], sampling: Sampling) -> tuple[np.ndarray, np.ndarray]:
    """The samples `(K, n)` of `legs` in `chart` and each leg's first row `bounds (len(legs)+1,)`
    (`sample_segments` of `leg_segments`), in one call of the compiled core where it runs and
    the chart has at most `COMPILED_UP_TO` links."""
    core = kernels()
    if core is None or chart.link_lengths.size > COMPILED_UP_TO:
        return sample_segments(leg_segments(chart, legs), len(legs), chart.link_lengths.size, sampling)
    d_from = np.array([leg.d_from for leg in legs])  # np.array of a few rows: half np.stack's cost
    return sample_lines(core, d_from, np.array([leg.d_to for leg in legs]) - d_from,
                        np.array([leg.sigma for leg in legs]), chart.kernel_arrays, float(chart.base_angle), sampling)
