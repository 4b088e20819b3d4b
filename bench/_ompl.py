"""A closed-loop planning problem posed to OMPL's constrained planning (the `ompl` package of
the `bench` extra), the way OMPL's own kinematic-chain demo poses a chain.

Encoding: the ambient space is the positions of the free joints `p_2 .. p_{n-1}` (`2(n-2)`
reals; `p_0` is the origin and `p_1` the fixed end of the base link), and the constraint is
the `n-1` link lengths `|p_{i+1} - p_i| = l_i` with `p_n = p_0`. The manifold has dimension
`n-3` and its points are exactly the closed configurations with the given base angle; angles
are read back as `atan2` of the link vectors.

Joint angles as ambient coordinates do not work here: the constraint is then periodic, the
manifold in R^(n-1) has infinitely many lifts of the goal, and the projected space's geodesic
walk toward a far sample stalls (in this session's probe RRTConnect grew 6 vertices in 2 s on
the Fig. 1 six-bar and found no path).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner import Linkage, closure_residual

try:
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou
except ImportError as exc:  # pragma: no cover - the bench extra is optional
    raise ImportError("bench.peers needs OMPL: pip install -e '.[bench]'") from exc

ou.setLogLevel(ou.LOG_ERROR)
ou.RNG.setSeed(1)  # before any sampler exists: the same problems in the same order sample the same way

SPACES = ("projected", "atlas")


def free_joints(linkage: Linkage, theta: np.ndarray) -> np.ndarray:
    """`(n,)` link angles -> `(n-2, 2)` positions of the free joints `p_2 .. p_{n-1}`."""
    return linkage.joint_positions(theta)[2:-1]


class LinkLengths(ob.Constraint):
    """`F(x)_i = |p_{i+1} - p_i| - l_i` for the `n-1` non-base links, with its Jacobian."""

    def __init__(self, lengths: np.ndarray, base_angle: float) -> None:
        n = lengths.size
        super().__init__(2 * (n - 2), n - 1)
        self.lengths = lengths
        self.p1 = lengths[0] * np.array([np.cos(base_angle), np.sin(base_angle)])

    def points(self, x) -> np.ndarray:
        """Ambient point `(2(n-2),)` -> all joints `(n, 2)` from `p_1` round to `p_n = p_0`."""
        return np.vstack([self.p1, np.asarray(x).reshape(-1, 2), np.zeros(2)])

    def function(self, x, out) -> None:
        d = np.diff(self.points(x), axis=0)
        out[:] = np.hypot(d[:, 0], d[:, 1]) - self.lengths[1:]

    def jacobian(self, x, out) -> None:
        d = np.diff(self.points(x), axis=0)
        u = d / np.hypot(d[:, 0], d[:, 1])[:, None]
        m = self.lengths.size - 1
        jac = np.zeros((m, m + 1, 2))
        k = np.arange(m)
        jac[k, k + 1] += u
        jac[k, k] -= u
        out[:, :] = jac[:, 1:-1, :].reshape(m, -1)


@dataclass(frozen=True)
class OmplRun:
    """One OMPL attempt: `solved` (an exact path), `seconds` spent in `solve`, the path
    `(K, n)` of unwrapped angles (empty when not solved) and its largest relative closure
    residual with the nominal lengths (NaN when not solved)."""

    solved: bool
    seconds: float
    path: np.ndarray
    closure_max: float


def ompl_plan(lengths, start, goal, space: str, time_limit: float,
              valid: Callable[[np.ndarray], bool] | None = None) -> OmplRun:
    """RRTConnect in OMPL's `space` ("projected" or "atlas") state space, for `time_limit` s;
    `valid(theta (n,))` is the state validity check (every state valid without it; OMPL checks
    a motion at its own resolution)."""
    if space not in SPACES:
        raise ValueError(f"expected `space` in {SPACES}, got {space!r}")
    L = np.asarray(lengths, dtype=float)
    n = L.size
    constraint = LinkLengths(L, float(start[0]))
    ambient = ob.RealVectorStateSpace(2 * (n - 2))
    bounds = ob.RealVectorBounds(2 * (n - 2))
    bounds.setLow(-L.sum() / 2)  # every joint is within half the perimeter of p_0
    bounds.setHigh(L.sum() / 2)
    ambient.setBounds(bounds)
    css = ob.ProjectedStateSpace(ambient, constraint) if space == "projected" else ob.AtlasStateSpace(ambient, constraint)
    csi = ob.ConstrainedSpaceInformation(css)
    setup = og.SimpleSetup(csi)
    dim = 2 * (n - 2)

    def angles(state) -> np.ndarray:
        links = np.diff(constraint.points([state[i] for i in range(dim)]), axis=0)
        return np.concatenate([[float(start[0])], np.arctan2(links[:, 1], links[:, 0])])

    if valid is None:
        setup.setStateValidityChecker(lambda state: True)  # no obstacles: only the loop closure
    else:
        setup.setStateValidityChecker(lambda state: bool(valid(angles(state))))
    first, last = css.allocState(), css.allocState()
    linkage = Linkage(L)
    first.copy([float(v) for v in free_joints(linkage, np.asarray(start, float)).ravel()])
    last.copy([float(v) for v in free_joints(linkage, np.asarray(goal, float)).ravel()])
    if space == "atlas":
        css.anchorChart(first)
        css.anchorChart(last)
    setup.setStartAndGoalStates(first, last)
    setup.setPlanner(og.RRTConnect(csi))
    t0 = time.perf_counter()
    setup.solve(time_limit)
    seconds = time.perf_counter() - t0
    if not setup.haveExactSolutionPath():
        return OmplRun(False, seconds, np.empty((0, n)), float("nan"))
    path = setup.getSolutionPath()
    path.interpolate()
    states = np.array([[path.getState(k)[i] for i in range(dim)] for k in range(path.getStateCount())])
    links = np.diff(np.stack([constraint.points(x) for x in states]), axis=1)  # (K, n-1, 2)
    theta = np.column_stack([np.full(len(states), float(start[0])), np.arctan2(links[..., 1], links[..., 0])])
    turns = np.round((np.asarray(start, float) - theta[0]) / (2 * np.pi))
    theta = np.unwrap(theta, axis=0) + 2 * np.pi * turns
    return OmplRun(True, seconds, theta, float(closure_residual(L, theta).max()))
