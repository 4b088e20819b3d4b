"""RRT-Connect among obstacles in reachable-distance space (obstacles.md section 4).

One chart of single links (`_lines.chart_for`) gives every configuration as diagonals in the
convex polytope D and a sign per triangle. Two trees grow from start and goal towards random
points of D with random signs (`planner.loop.chart.random_point`); the first target is the goal
itself. The local planner is exact: straight lines in D with the signs held, through a point of
a face wherever a triangle whose sign differs must flip (`_flips.flip_legs`). It is cut into
pieces of at most `PIECE` (in units of the total length), each certified clear by
`_lines.certify_lines`, and kept up to the first piece that is not: every edge of a tree is a
certified exact motion. Each tree goes as far as it can towards its target (RRT-Connect's
"connect" for both trees: on these problems it needed fewer nodes than shorter extensions).
When the trees meet, the legs from start to goal are sampled to the path contract and the path
passes `check_clearance`. Probabilistic: a path found is certified, "none found" in the time is
not a proof of anything.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from planner import clock
from planner.errors import ConstructionError
from planner.loop.chart import Chart, Coordinates, random_point
from planner.loop.flips import EmptyFace, Leg, flip_legs, resolve_signs
from planner.loop.geometry import wrap
from planner.loop.linkage import Linkage
from planner.loop.sampling import Sampling

from ._lines import certify_legs, certify_lines, chart_for
from .clearance import Clearance
from .model import Obstacles

__all__ = ["MAX_NODES", "PIECE", "RrtAnswer", "rrt_connect"]

#: The longest piece of a local plan certified as one line (in D, in units of the total length).
PIECE = 0.025
#: The most nodes per tree (a bound on the search's memory).
MAX_NODES = 20000
#: Seed of the search's random points (answers are reproducible).
SEED = 20261217


@dataclass(frozen=True)
class RrtAnswer:
    """What RRT-Connect found: the certified path's `cleared` (a `Clearance`: the path `(K, n)`
    with its certified clearance) or None, the configurations it checked (`samples`), the
    trees' `nodes` and its `seconds`."""

    cleared: Clearance | None
    samples: int
    nodes: int
    seconds: float

    @property
    def path(self) -> np.ndarray | None:
        return None if self.cleared is None else self.cleared.path


@dataclass(frozen=True)
class _Point:
    """A configuration in the chart: diagonals `d (m-1,)`, signs `s (m-2,)` (none 0) and its
    link angles `theta (n,)`."""

    d: np.ndarray
    s: np.ndarray
    theta: np.ndarray


class _Tree:
    """Nodes, each with its parent and the legs from the parent to it."""

    def __init__(self, root: _Point) -> None:
        self.points = [root]
        self.parent = [-1]
        self.legs: list[list[Leg]] = [[]]
        self._theta = np.empty((64, root.theta.size))
        self._theta[0] = root.theta

    def __len__(self) -> int:
        return len(self.points)

    def nearest(self, theta: np.ndarray) -> int:
        """The node nearest to `theta (n,)` in link angles."""
        return int(np.argmin((wrap(self._theta[: len(self)] - theta) ** 2).sum(axis=1)))

    def add(self, parent: int, point: _Point, legs: list[Leg]) -> int:
        i = len(self)
        if i == self._theta.shape[0]:
            self._theta = np.concatenate([self._theta, np.empty_like(self._theta)])
        self._theta[i] = point.theta
        self.points.append(point)
        self.parent.append(parent)
        self.legs.append(legs)
        return i

    def route(self, i: int) -> list[Leg]:
        """Legs from the root to node `i`."""
        parts = []
        while i > 0:
            parts.append(self.legs[i])
            i = self.parent[i]
        return [leg for legs in parts[::-1] for leg in legs]


def _reversed(legs: list[Leg]) -> list[Leg]:
    """The same motion backwards (a sign changes where its triangle is flat, either way)."""
    return [Leg(leg.d_to, leg.d_from, leg.sigma, ()) for leg in legs[::-1]]


def _pieces(legs: list[Leg]) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[int]]:
    """`legs` cut into pieces of at most `PIECE`, each leg into equal ones (at the parameters
    `np.linspace(0, 1, count + 1)` gives): the pieces' starts and ends `(P, m-1)`, signs
    `(P, m-2)` and the leg each belongs to."""
    counts = [max(1, math.ceil(float(np.sqrt(delta @ delta)) / PIECE)) for delta in (leg.d_to - leg.d_from for leg in legs)]
    owner = np.repeat(np.arange(len(legs)), counts)
    begins = np.stack([leg.d_from for leg in legs])[owner]
    delta = np.stack([leg.d_to - leg.d_from for leg in legs])[owner]
    step = 1.0 / np.asarray(counts, dtype=float)[owner]
    k = np.arange(owner.size) - np.repeat(np.cumsum([0, *counts[:-1]]), counts)
    after = (k + 1) * step
    after[k + 1 == np.asarray(counts)[owner]] = 1.0  # linspace's last parameter is 1 exactly
    sigma = np.stack([leg.sigma for leg in legs])[owner]
    return begins + (k * step)[:, None] * delta, begins + after[:, None] * delta, sigma, owner.tolist()


class _Steer:
    """The certified local planner (see the module's docstring)."""

    def __init__(self, chart: Chart, linkage: Linkage, obstacles: Obstacles) -> None:
        self.chart, self.linkage, self.obstacles = chart, linkage, obstacles
        self.samples = 0

    def __call__(self, a: _Point, b: _Point) -> tuple[list[Leg], _Point, bool] | None:
        """Certified legs from `a` towards `b`, the point they reach and whether it is `b`; None
        when not even the first piece is certified."""
        try:
            legs = flip_legs(self.chart, Coordinates(a.d, a.s, b.d, b.s))
        except (EmptyFace, ConstructionError):
            return None
        d_from, d_to, sigma, owner = _pieces(legs)
        ok, used = certify_lines(self.chart, self.linkage, self.obstacles, d_from, d_to, sigma)
        self.samples += used
        if ok.all():
            return legs, b, True
        kept = int(np.argmin(ok))  # the pieces before the first one not certified
        if kept == 0:
            return None
        k, d = owner[kept - 1], d_to[kept - 1]
        at_end = owner[kept] != k  # the last kept piece ends its leg: the next leg's signs hold there
        s = legs[k + 1].sigma if at_end else legs[k].sigma
        done = [*legs[:k], Leg(legs[k].d_from, d, legs[k].sigma, ())]
        return done, _Point(d, s, self.chart.angles(d[None], s)[0]), False


def rrt_connect(linkage: Linkage, start: np.ndarray, goal: np.ndarray, obstacles: Obstacles, sampling: Sampling,
                deadline: float) -> RrtAnswer:
    """Search for a certified path from `start` to `goal` `(n,)` (both closed and clear, same
    component) until `deadline` (a `perf_counter` time) or `MAX_NODES` nodes per tree. The path
    `(K, n)` meets the path contract with `sampling.max_step` and has passed `check_clearance`
    (its added samples included, at most `sampling.max_samples`)."""

    began = time.perf_counter()
    L = linkage.lengths / linkage.total
    found = chart_for(L, start, goal)
    if found is None:
        return RrtAnswer(None, 0, 0, time.perf_counter() - began)
    chart, d_s, s_s, d_g, s_g = found
    rng = np.random.default_rng(SEED)
    steer = _Steer(chart, linkage, obstacles)
    from_start = _Tree(_Point(d_s, resolve_signs(s_s, s_s), start))
    goal_point = _Point(d_g, resolve_signs(s_g, s_g), goal)
    from_goal = _Tree(goal_point)
    side = linkage.component(start)
    grow, other = from_start, from_goal
    target: _Point | None = goal_point  # first the chart's own route to the goal
    while clock.now() < deadline and len(grow) + len(other) < 2 * MAX_NODES:
        if target is None:
            d, s = random_point(chart.unit_lengths, rng)
            target = _Point(d, s, chart.angles(d[None], s)[0])
            if side and linkage.component(target.theta) != side:
                target = None
                continue
        near = grow.nearest(target.theta)
        got = steer(grow.points[near], target)
        target = None
        if got is not None:
            new = grow.add(near, got[1], got[0])
            near_b = other.nearest(got[1].theta)
            joined = steer(other.points[near_b], got[1])
            if joined is not None:
                met = other.add(near_b, joined[1], joined[0])
                if joined[2]:
                    a, b = grow.route(new), other.route(met)
                    legs = a + _reversed(b) if grow is from_start else b + _reversed(a)
                    cleared, _ = certify_legs(chart, linkage, start, goal, obstacles, sampling, legs)
                    if isinstance(cleared, Clearance):  # else the check found what the pieces' certificates missed
                        return RrtAnswer(cleared, steer.samples + cleared.path.shape[0], len(grow) + len(other),
                                         time.perf_counter() - began)
        grow, other = other, grow
    return RrtAnswer(None, steer.samples, len(grow) + len(other), time.perf_counter() - began)

