"""RRT-Connect among obstacles for chains too long for the grid (obstacles.md section 4).

Two trees grow from start and goal towards random configurations (uniform in D with random
signs, `planner.random`). The local planner between two configurations is the obstacle-free
complete plan (a path of exact closed motions, certified by `check_clearance`), cut at the first
sample it cannot certify: every edge of a tree is a certified exact motion. An extension keeps
at most `EXTEND_SAMPLES` samples of that plan; a connection tries the whole plan to the other
tree's newest node. Probabilistic: a path found is certified, "none found" in the time is not a
proof of anything.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ._geometry import wrap
from ._sampling import assemble
from .clearance import CollisionError, check_clearance
from .errors import PlannerError
from .linkage import Linkage
from .obstacles import Obstacles

__all__ = ["RrtAnswer", "rrt_connect"]

#: Samples of the local plan an extension keeps (how far a tree grows per step).
EXTEND_SAMPLES = 24
#: The most nodes per tree (a bound on the search's memory).
MAX_NODES = 20000
#: Seed of the search's random configurations (answers are reproducible).
SEED = 20261217


@dataclass(frozen=True)
class RrtAnswer:
    """What RRT-Connect found: `path (K, n)` (certified) or None, the configurations it checked
    (`samples`), the trees' `nodes` and its `seconds`."""

    path: np.ndarray | None
    samples: int
    nodes: int
    seconds: float


class _Tree:
    """Nodes `(N, n)`, each with its parent and the certified rows from the parent to it."""

    def __init__(self, root: np.ndarray) -> None:
        self.nodes = [root]
        self.parent = [-1]
        self.rows: list[np.ndarray] = [root[None]]
        self._stack = root[None].copy()

    def nearest(self, q: np.ndarray) -> int:
        return int(np.argmin((wrap(self._stack - q) ** 2).sum(axis=1)))

    def add(self, parent: int, rows: np.ndarray) -> int:
        self.nodes.append(rows[-1])
        self.parent.append(parent)
        self.rows.append(rows)
        self._stack = np.vstack([self._stack, rows[-1]])
        return len(self.nodes) - 1

    def route(self, i: int) -> np.ndarray:
        """Rows from the root to node `i`."""
        parts = []
        while i > 0:
            parts.append(self.rows[i][1:])
            i = self.parent[i]
        return np.concatenate([self.rows[0], *parts[::-1]])


class _Steer:
    """The certified local planner (see the module's docstring)."""

    def __init__(self, linkage: Linkage, obstacles: Obstacles, max_step: float) -> None:
        self.linkage, self.obstacles, self.max_step = linkage, obstacles, max_step
        self.samples = 0

    def __call__(self, a: np.ndarray, b: np.ndarray, keep: int | None) -> tuple[np.ndarray | None, bool]:
        """Certified rows from `a` towards `b` (None: no progress) and whether they reach `b`."""
        from ._plan import plan

        try:
            free = plan(self.linkage, a, b, self.max_step)
        except PlannerError:
            return None, False
        if not free.exists or free.path is None:
            return None, False
        rows = free.path if keep is None else free.path[:keep]
        whole = rows.shape[0] == free.path.shape[0]
        while rows.shape[0] > 1:
            self.samples += rows.shape[0]
            try:
                return check_clearance(self.linkage, rows, self.obstacles, self.max_step).path, whole
            except CollisionError as exc:
                rows, whole = rows[: max(1, min(exc.sample, rows.shape[0] - 1))], False
        return None, False


def rrt_connect(linkage: Linkage, start: np.ndarray, goal: np.ndarray, obstacles: Obstacles, max_step: float,
                deadline: float) -> RrtAnswer:
    """Search for a certified path from `start` to `goal` `(n,)` (both closed and clear, same
    component) until `deadline` (a `perf_counter` time) or `MAX_NODES` nodes per tree."""
    from .random import random_configuration

    began = time.perf_counter()
    rng = np.random.default_rng(SEED)
    steer = _Steer(linkage, obstacles, max_step)
    from_start, from_goal = _Tree(start), _Tree(goal)
    side = linkage.component(start)
    grow, other = from_start, from_goal
    while time.perf_counter() < deadline and len(grow.nodes) + len(other.nodes) < 2 * MAX_NODES:
        q = random_configuration(linkage.lengths, rng, float(start[0]))
        if side and linkage.component(q) != side:
            continue
        near = grow.nearest(q)
        rows, _ = steer(grow.nodes[near], q, EXTEND_SAMPLES)
        if rows is not None:
            new = grow.add(near, rows)
            target = grow.nodes[new]
            near_b = other.nearest(target)
            rows_b, reached = steer(other.nodes[near_b], target, None)
            if rows_b is not None:
                joined = other.add(near_b, rows_b)
                if reached:
                    a = grow.route(new)
                    b = other.route(joined)
                    rows_all = np.concatenate([a, b[::-1][1:]]) if grow is from_start else np.concatenate([b, a[::-1][1:]])
                    path = assemble(start, goal, rows_all)
                    cleared = check_clearance(linkage, path, obstacles, max_step)
                    return RrtAnswer(cleared.path, steer.samples, len(grow.nodes) + len(other.nodes),
                                     time.perf_counter() - began)
        grow, other = other, grow
    return RrtAnswer(None, steer.samples, len(grow.nodes) + len(other.nodes), time.perf_counter() - began)
