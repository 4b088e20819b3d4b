"""Straight lines in one chart of reachable-distance space, certified clear of obstacles
(obstacles.md sections 2 and 4): the local motions of both searches among obstacles.

A line `d_from -> d_to` in D with the signs held is an exact closed motion; a search's answer is
its legs from start to goal, sampled to the path contract and certified once more
(`certify_legs`). It is certified when
the travel bound of section 2 holds between samples of it: endpoints and a few interior points
first, then more (`LINE_SAMPLES`); a line on which a sample collides, or that is still uncertain
after the last refinement, is not certified.
"""

from __future__ import annotations

import numpy as np

from planner.core import kernels
from planner.errors import PathError
from planner.loop.chart import Chart, candidate_orders
from planner.loop.flips import Leg, sample_legs
from planner.loop.geometry import wrap
from planner.loop.linkage import Linkage
from planner.loop.sampling import Sampling, assemble

from .clearance import Clearance, check_clearance, half_travel, is_clear
from .model import Obstacles, link_clearance

__all__ = ["LINE_SAMPLES", "certify_legs", "certify_lines", "certify_lines_reference", "chart_for"]

#: Samples per line the check refines to (endpoints first, then these many intervals).
LINE_SAMPLES = (4, 16)


def chart_for(L: np.ndarray, start: np.ndarray, goal: np.ndarray) -> tuple[Chart, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """The first chart of single links (`candidate_orders` of `L (n,)`, lengths normalised by
    their sum) in which `start` and `goal` `(n,)` have usable coordinates, with their diagonals
    `(m-1,)` and signs `(m-2,)`: `(chart, d_start, s_start, d_goal, s_goal)`; None if no order has."""
    for order in candidate_orders(L):
        chart = Chart.of_links(L, order, float(start[0]))
        coords = chart.usable_coordinates(start, goal)
        if coords is not None:
            return chart, coords.d_x, coords.s_x, coords.d_g, coords.s_g
    return None


def certify_lines(chart: Chart, linkage: Linkage, obstacles: Obstacles, d_from: np.ndarray, d_to: np.ndarray,
                  sigma: np.ndarray) -> tuple[np.ndarray, int]:
    """Which straight lines `d_from -> d_to (E, m-1)` of `chart` with signs `sigma (E, m-2)` are
    certified clear of `obstacles`, `(E,)` bool, and how many configurations that took. The
    compiled core's `certify_lines`, line by line in one pass (`certify_lines_reference` is its
    numpy twin, stage by stage over the lines)."""
    core = kernels()
    if core is None or not len(obstacles):
        return certify_lines_reference(chart, linkage, obstacles, d_from, d_to, sigma)
    ok = np.empty(d_from.shape[0], dtype=np.uint8)
    used = core.certify_lines(np.ascontiguousarray(d_from, dtype=float), np.ascontiguousarray(d_to, dtype=float),
                              np.ascontiguousarray(sigma, dtype=np.int8), *chart.kernel_arrays, float(chart.base_angle),
                              np.ascontiguousarray(linkage.lengths, dtype=float), obstacles.margin,
                              not obstacles.margin > 0, *_STAGES, *obstacles.packed.per_obstacle, ok)
    return ok.view(bool), int(used)


def _stages() -> tuple[np.ndarray, np.ndarray]:
    """`LINE_SAMPLES`' parameters along a line, as the compiled core reads them: all stages' `t`
    one after another, and where each stage's begin (the last entry: where they end)."""
    ts = [np.linspace(0.0, 1.0, parts + 1) for parts in LINE_SAMPLES]
    return np.concatenate(ts), np.cumsum([0] + [t.size for t in ts]).astype(np.intp)


_STAGES = _stages()


def certify_lines_reference(chart: Chart, linkage: Linkage, obstacles: Obstacles, d_from: np.ndarray, d_to: np.ndarray,
                            sigma: np.ndarray) -> tuple[np.ndarray, int]:
    """`certify_lines` in numpy (the compiled core's twin)."""
    E = d_from.shape[0]
    ok = np.zeros(E, dtype=bool)
    todo = np.arange(E)
    used = 0
    for parts in LINE_SAMPLES:
        if not todo.size:
            break
        t = np.tile(np.linspace(0.0, 1.0, parts + 1), todo.size)
        which = np.repeat(np.arange(todo.size), parts + 1)
        th = chart.line_angles(d_from[todo], d_to[todo] - d_from[todo], sigma[todo], which, t)
        used += th.shape[0]
        dist, _ = link_clearance(linkage, th, obstacles)
        clear = (dist[:, 1:] - obstacles.margin).reshape(todo.size, parts + 1, -1)
        moved = np.abs(wrap(np.diff(th.reshape(todo.size, parts + 1, -1), axis=1))) * linkage.lengths
        half = half_travel(moved)
        bounds = np.minimum(clear[:, :-1], clear[:, 1:]) - half
        certified = is_clear(bounds, obstacles.margin).all(axis=(1, 2))
        hit = ~is_clear(clear, obstacles.margin).all(axis=(1, 2))
        ok[todo[certified]] = True
        todo = todo[~certified & ~hit]
    return ok, used


def certify_legs(chart: Chart, linkage: Linkage, start: np.ndarray, goal: np.ndarray, obstacles: Obstacles,
                 sampling: Sampling, legs: list[Leg]) -> tuple[Clearance | PathError, np.ndarray]:
    """The motion along `legs` of `chart` from `start` to `goal` `(n,)`, sampled to the path
    contract (`sampling`) and certified by `check_clearance` (at most `sampling.max_samples`
    samples): its `Clearance`, or the `PathError` that refused it (a `CollisionError` names the
    sample); and `bounds (len(legs)+1,)`, the rows where each leg begins."""
    rows, bounds = sample_legs(chart, legs, sampling)
    path = assemble(start, goal, rows)
    try:
        linkage.check_path(path, sampling.max_step, start=start, goal=goal)
        return check_clearance(linkage, path, obstacles, sampling.max_step, max_samples=sampling.max_samples), bounds
    except PathError as exc:
        return exc, bounds
