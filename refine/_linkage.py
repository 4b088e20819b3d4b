"""Refining a linkage's planned path (linkages.md section 5): with two or more inputs smoothed
first (`_linkage_smooth`: the inputs at knots, the constructions in between, every dyad on its
planned orientation); then TOPP-RA in the path's own length
(`planner.linkages.arclength`), under velocity and acceleration limits per coordinate and the
inputs' torque or force limits, at rest at both ends and at every corner (where a grid plan's legs
meet at an angle), with the exact derivatives of the velocity analysis at every sample; without
limits, unit duration in the path's length. With mass properties, the inverse dynamics along the
timed motion (`planner.linkages.dynamics`).

Every sample is exact: the plan's own (one input, or a motion that could not be smoothed) or the
constructions at the smoothed inputs; the timing adds times, velocities and accelerations, never
a point of its own.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from planner.linkages.arclength import PathRates, curve_rates, path_rates
from planner.linkages.clearance import LinkageClearance, check_linkage_clearance
from planner.linkages.construct import Construction
from planner.linkages.dynamics import LinkageDynamics, LinkageInertia, inverse_dynamics, torque_coefficients
from planner.linkages.motion import LinkagePlan
from planner.obstacles import CollisionError, Obstacles

from ._linkage_smooth import smooth_inputs
from ._refine import TIMING_SHARE, Status
from ._timing import active_limits, parameterize, time_optimal_seconds

__all__ = ["LinkageRefineResult", "LinkageTiming", "refine_linkage", "time_linkage"]


@dataclass(frozen=True)
class LinkageTiming:
    """A timed linkage path: `times` `(K,)` seconds from the start, the coordinates' `velocities`
    and `accelerations` `(K, c)` (at a corner, where the motion stops, the acceleration leaving it),
    the path speed `sd` and acceleration `sdd` `(K,)` in its length (leaving each sample), and
    whether TOPP-RA `timed` it (False: unit duration in the path's length)."""

    times: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    timed: bool


class _Sampled:
    """A toppra geometric path that knows its values and derivatives at its gridpoints only
    (exact ones, from the velocity analysis): `s` `(G,)`, `q`, `dq`, `ddq` `(G, c)`."""

    def __init__(self, s: np.ndarray, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> None:
        self.s, self.values = s, (q, dq, ddq)

    @property
    def dof(self) -> int:
        return self.values[0].shape[1]

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([self.s[0], self.s[-1]])

    def index(self, x) -> np.ndarray:
        """The samples at path positions `x` (which must be the gridpoints)."""
        x = np.asarray(x, dtype=float)
        i = np.clip(np.searchsorted(self.s, x), 0, self.s.size - 1)
        lower = np.clip(i - 1, 0, self.s.size - 1)
        i = np.where(np.abs(self.s[lower] - x) < np.abs(self.s[i] - x), lower, i)
        if not np.allclose(self.s[i], x, rtol=0.0, atol=1e-9 * max(self.s[-1], 1e-300)):
            raise ValueError("a sampled linkage path is known at its own samples only")
        return i

    def __call__(self, x, order: int = 0) -> np.ndarray:
        return self.values[order][self.index(x)]


#: The inputs' torque or force coefficients along a path, `(a, b, c)` each `(2, K, a)` (arriving,
#: leaving each sample): the forces are `a sdd + b sd^2 + c`.
ForceCoefficients = tuple[np.ndarray, np.ndarray, np.ndarray]


def time_linkage(rates: PathRates, vmax: np.ndarray | None, amax: np.ndarray | None,
                 torque: tuple[ForceCoefficients, np.ndarray] | None = None) -> LinkageTiming:
    """The path `rates` timed under `|velocity| <= vmax` and `|acceleration| <= amax` `(c,)` per
    coordinate (inf: unlimited; None for both: unit duration) and, with `torque = (coefficients,
    limit (a,))`, the inputs' forces within `limit`, stopping at each corner.

    Raises RuntimeError if TOPP-RA finds no parameterisation of a stretch.
    """
    K, c = rates.Q.shape
    if vmax is None or amax is None:
        total = max(float(rates.s[-1]), 1e-300)
        dQ, ddQ = rates.dQ[1].copy(), rates.ddQ[1].copy()
        return LinkageTiming(rates.s / total, dQ * total, ddQ * total * total, np.full(K, total), np.zeros(K), False)
    times, vel, acc = np.zeros(K), np.zeros((K, c)), np.zeros((K, c))
    speed, accel = np.zeros(K), np.zeros(K)
    offset = 0.0
    for a, b in rates.segments:
        dq, ddq = rates.dQ[1, a:b + 1].copy(), rates.ddQ[1, a:b + 1].copy()
        dq[-1], ddq[-1] = rates.dQ[0, b], rates.ddQ[0, b]  # the stretch arrives at its last sample
        s = rates.s[a:b + 1] - rates.s[a]
        path = _Sampled(s, rates.Q[a:b + 1], dq, ddq)
        limit = None
        if torque is not None:
            stretch = tuple(np.concatenate([x[1, a:b], x[0, b:b + 1]]) for x in torque[0])
            limit = (lambda _path, grid, cf=stretch, p=path: tuple(x[p.index(grid)] for x in cf), torque[1])
        t, sd, u = parameterize(path, s, vmax, amax, limit)
        times[a:b + 1] = offset + t
        vel[a:b + 1] = dq * sd[:, None]
        acc[a:b] = (ddq * (sd * sd)[:, None] + dq * u[:, None])[:-1]
        acc[b] = ddq[-1] * sd[-1] ** 2 + dq[-1] * u[-1]
        speed[a:b + 1], accel[a:b + 1] = sd, u
        offset = times[b]
    return LinkageTiming(times, vel, acc, speed, accel, True)


@dataclass(frozen=True)
class LinkageRefineResult:
    """`refine_linkage`'s answer. status: OPTIMAL with one input (the motion is its circuit: nothing
    to smooth) or two or more smoothed (ACCEPTABLE: to Ipopt's acceptable level), FALLBACK when
    they could not be smoothed (the planned path), UNTIMED when limits were given but TOPP-RA found
    no timing or the time limit left no room for it (unit-duration times). path `(K, c)`: the
    coordinates (the plan's, or the smoothed motion's dense exact samples), points `(K, P, 2)`,
    signs `(K, m)`; times `(K,)`, velocities and accelerations `(K, c)`; dynamics with
    mass properties (`LinkageDynamics`: the inputs' forces `(K, a)`, the pins' reactions); active:
    runs of samples where a limit is active (`_timing.active_limits`: velocity and acceleration by
    coordinate, torque by input); clearance: among obstacles, the path's certified
    `LinkageClearance`; metrics: samples, corners, dead_points, timing ("toppra" or
    "unit duration"), seconds, and when smoothing ran smoothing (Ipopt's status), iterations, solves,
    knots."""

    status: Status
    path: np.ndarray
    points: np.ndarray
    signs: np.ndarray
    times: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    message: str
    metrics: dict = field(default_factory=dict)
    dynamics: LinkageDynamics | None = None
    active: tuple[dict, ...] = ()
    clearance: LinkageClearance | None = None


def _coefficients(construction: Construction, inertia: LinkageInertia, U: np.ndarray, signs: np.ndarray,
                  rates: PathRates) -> ForceCoefficients:
    """The inputs' force coefficients `(2, K, a)` each, arriving at and leaving every sample of a
    path with inputs `U` `(K, a)` and signs `(K, m)`."""
    a, B = len(construction.linkage.inputs), len(construction.linkage.links)
    sides: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    for side in (0, 1):
        if side == 1 and not rates.corners:
            sides.append(sides[0])
            continue
        sides.append(torque_coefficients(construction, inertia, U, signs, rates.X, rates.dX[side], rates.ddX[side],
                                         rates.dQ[side][:, a:a + B], rates.ddQ[side][:, a:a + B]))
    return tuple(np.stack([sides[0][k], sides[1][k]]) for k in range(3))  # type: ignore[return-value]


@dataclass(frozen=True)
class _Motion:
    """A motion to time: inputs `U` `(K, a)`, signs `(K, m)`, coordinates `Q` `(K, c)`, points
    `X` `(K, P, 2)`, and its rates in its own length."""

    U: np.ndarray
    signs: np.ndarray
    Q: np.ndarray
    X: np.ndarray
    rates: PathRates


def _smoothed(construction: Construction, plan: LinkagePlan, knots: int, max_step: float, deadline: float,
              words: list[str], metrics: dict, obstacles: Obstacles | None,
              inputs_words: Callable[[np.ndarray], str]) -> tuple[_Motion | None, Status, LinkageClearance | None]:
    """A plan of two or more inputs smoothed (`_linkage_smooth`), or None (and why, in `words`)."""
    assert plan.path is not None and plan.signs is not None
    a = len(construction.linkage.inputs)
    if plan.dead_points or plan.change_points or (plan.signs != plan.signs[0]).any():
        words.append("not smoothed (it flips a dyad at a dead curve, which the smoothing does not cross yet): the planned "
                     "path")
        return None, Status.FALLBACK, None
    out = smooth_inputs(construction, plan.path[:, :a], plan.path, plan.signs[0], knots, max_step, deadline)
    metrics.update(smoothing=out.status, iterations=out.iterations, solves=out.solves, knots=knots)
    if not out.ok or out.U is None or out.dU is None or out.ddU is None or out.X is None or out.Q is None:
        why = out.status if out.status.startswith("time limit") else f"Ipopt: {out.status}"
        words.append(f"not smoothed ({why}): the planned path")
        return None, Status.FALLBACK, None
    signs = np.broadcast_to(plan.signs[0], (out.U.shape[0], plan.signs.shape[1]))
    cleared = None
    if obstacles is not None:
        try:
            cleared = check_linkage_clearance(construction, out.U, np.array(signs), out.X, obstacles, inputs_words, out.bow)
        except CollisionError as exc:
            words.append(f"not smoothed (the smoothed motion is not certified clear of the obstacles: {exc}): the planned "
                         "path")
            return None, Status.FALLBACK, None
    rates = curve_rates(construction, out.U, out.dU, out.ddU, signs, out.Q, out.X)
    words.append(f"smoothed over {knots} knots (Ipopt: {out.status}), every dyad kept on its planned orientation")
    status = Status.OPTIMAL if out.status == "Solve_Succeeded" else Status.ACCEPTABLE
    return _Motion(out.U, np.array(signs), out.Q, out.X, rates), status, cleared


def refine_linkage(construction: Construction, plan: LinkagePlan, limits: tuple[np.ndarray, np.ndarray] | None,
                   time_limit_s: float = float("inf"), inertia: LinkageInertia | None = None,
                   torque: np.ndarray | None = None, knots: int = 64, max_step: float = 0.05,
                   obstacles: Obstacles | None = None,
                   inputs_words: Callable[[np.ndarray], str] = str) -> LinkageRefineResult:
    """The plan `plan` (with a path) of `construction`'s linkage, smoothed over `knots` knots with
    two or more inputs, timed under `limits` (`(vmax, amax)` per coordinate, or None for unit
    duration) and, with `inertia`, `torque` `(a,)` (the inputs' torque or force limits, inf:
    unlimited), within `time_limit_s` seconds; with `inertia`, its inverse dynamics. Its samples'
    steps are within `max_step`. Among `obstacles` (the plan's path certified clear already, its
    `clearance`), a smoothed motion is certified clear between samples too, or the planned path is
    kept; `inputs_words(u)` names inputs in a contact's message."""
    started = time.perf_counter()
    assert plan.path is not None and plan.points is not None and plan.signs is not None
    inputs = len(construction.linkage.inputs)
    metrics: dict = {}
    words: list[str] = []
    motion = None
    cleared = plan.clearance
    if inputs == 1:
        status = Status.OPTIMAL
        words.append("one input: the motion is its circuit, nothing to smooth")
    else:
        motion, status, smoothed_clear = _smoothed(construction, plan, knots, max_step,
                                                   started + (1.0 - TIMING_SHARE) * time_limit_s, words, metrics,
                                                   obstacles, inputs_words)
        if motion is not None:
            cleared = smoothed_clear
    if motion is None:
        motion = _Motion(plan.path[:, :inputs], plan.signs, plan.path, plan.points,
                         path_rates(construction, plan.path[:, :inputs], plan.signs, plan.path, plan.points))
    rates = motion.rates
    K, c = motion.Q.shape
    coefficients = None if inertia is None or torque is None else \
        _coefficients(construction, inertia, motion.U, motion.signs, rates)
    timing = None
    if limits is not None:
        left = time_limit_s - (time.perf_counter() - started)
        if time_optimal_seconds(K, c) > left:
            words.append(f"untimed: timing {K} samples would take longer than the {left:.3g} s left")
        else:
            try:
                timing = time_linkage(rates, *limits, None if coefficients is None or torque is None
                                      else (coefficients, torque))
            except RuntimeError as exc:
                words.append(f"untimed: {exc}")
        if timing is None:
            status = Status.UNTIMED
        else:
            corners = f", stopping at its {len(rates.corners)} corners" if rates.corners else ""
            words.append(f"timed by TOPP-RA under the limits{corners}")
    if timing is None:
        timing = time_linkage(rates, None, None)
        if limits is None:
            words.append("unit duration in the path's length (give `limits` for a timing)")
    if plan.dead_points:
        words.append(f"the path passes {len(plan.dead_points)} dead point(s), where the inputs cannot drive the "
                     "mechanism alone (a dyad in line)")
    dynamics = None
    active: tuple[dict, ...] = ()
    if inertia is not None and timing.timed:
        B = len(construction.linkage.links)
        sd, sdd = timing.sd, timing.sdd
        acc = rates.dX[1] * sdd[:, None, None] + rates.ddX[1] * (sd * sd)[:, None, None]
        alpha = rates.dQ[1][:, inputs:inputs + B] * sdd[:, None] + rates.ddQ[1][:, inputs:inputs + B] * (sd * sd)[:, None]
        dynamics = inverse_dynamics(construction, inertia, motion.U, motion.signs, motion.X, acc, alpha,
                                    timing.velocities[:, :inputs])
    if timing.timed and limits is not None:
        values = {"velocity": (timing.velocities, limits[0]), "acceleration": (timing.accelerations, limits[1])}
        if dynamics is not None and torque is not None:
            values["torque"] = (dynamics.forces, torque)
        active = tuple(active_limits(values))
    metrics.update(samples=K, corners=len(rates.corners), dead_points=len(plan.dead_points),
                   timing="toppra" if timing.timed else "unit duration", seconds=time.perf_counter() - started)
    return LinkageRefineResult(status, motion.Q, motion.X, motion.signs, timing.times, timing.velocities,
                               timing.accelerations, "; ".join(words) + ".", metrics, dynamics, active, cleared)
