"""`refine()`: smooth a valid path under loop closure, sample it densely and exactly, time it.

Steps: check the input path; resample it to `knots` by arc length (the initial guess, projected
onto closure); solve for the knots (`_solve.solve_knots`: the structured Newton solver or
Ipopt, margins added only where needed); sample densely; check every sample against the path
contract (`planner.check_path`). Any failure, or no convergence before the deadline
(`time_limit_s` bounds the whole call), gives `status="fallback"` with the input path: nothing
the planner found is lost. The final path is then timed.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

import planner

from ._dense import densify
from ._metrics import closure_max, max_kink, smoothness
from ._options import Limits, RefineOptions
from ._paths import largest_steps, resample
from ._solve import solve_knots
from ._timing import time_optimal, unit_duration
from .errors import PathError, RefineError, RefineOptionError

#: Radians inside the joint limits that the knots keep at first, and how many solves may widen
#: it (the dense samples between knots bulge by about the square of a knot step times the
#: curvature: measured 2e-3 rad on the six-bar at 40 knots; each further solve keeps the knots
#: 3 times the last excess further in, and the third kept them there).
JOINT_LIMIT_SLACK = 1e-4
JOINT_LIMIT_ATTEMPTS = 5
#: Share of `time_limit_s` kept for dense sampling and timing after the solve.
TIMING_SHARE = 0.15


class Status(StrEnum):
    """How a refinement ended (equal to its string value)."""

    OPTIMAL = "optimal"
    ACCEPTABLE = "acceptable"
    FALLBACK = "fallback"


@dataclass(frozen=True)
class RefineResult:
    """Answer of `refine()`.

    status: OPTIMAL, ACCEPTABLE (Ipopt's acceptable level) or FALLBACK (the input path,
        valid, returned because the solve or a check failed; `message` says which).
    path: `(K, n)` link angles, unwrapped, base fixed; same guarantees as a planner path.
    times: `(K,)` seconds from the start (unit duration by arc length without limits).
    velocities, accelerations: `(K, n)` of the joint angles (joint i between links i-1 and i).
    metrics: closure_residual_max, max_step, smoothness_before/after, max_kink_before/after
        (radians), solver ("structured", "ipopt", "ipopt with margins" or "none"), iterations
        (of all solvers), structured_iterations, ipopt_iterations, build_seconds (building
        Ipopt's NLP, or looking it up when `cached`), solve_seconds, ipopt_status, margins,
        seconds (the whole call), ...
    message: what happened, in a sentence.
    knots: `(knots, n)` the last iterate (closed), or None if no solve ran.
    """

    status: Status
    path: np.ndarray
    times: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    metrics: dict = field(default_factory=dict)
    message: str = ""
    knots: np.ndarray | None = None


def _linkage(lengths: object) -> planner.Linkage:
    try:
        return planner.Linkage(lengths).require_closable()
    except planner.PlannerError as exc:
        raise RefineError.of(exc) from None


def _input_path(linkage: planner.Linkage, path: object, max_step: float, start: object, goal: object) -> np.ndarray:
    """The user's path `(K, n)` checked against the contract with the input tolerance."""
    try:
        return linkage.check_path(path, max_step, start=start, goal=goal, closure_tol=planner.INPUT_CLOSURE_TOL)
    except planner.PathError as exc:
        raise PathError.of(exc) from None


def _contract_violation(linkage: planner.Linkage, path: np.ndarray, max_step: float, ends: np.ndarray) -> str | None:
    """Why the refined `path` breaks the path contract (it must join the input's `ends`), or None."""
    try:
        linkage.check_path(path, max_step, start=ends[0], goal=ends[-1])
    except planner.PathError as exc:
        return str(exc)
    return None


def _mechanism(linkage: planner.Linkage, joint_limits: Sequence[Sequence[float] | None] | None,
               joint_names: Sequence[str] | None) -> planner.Mechanism | None:
    """The joint limits as a `planner.Mechanism` (None without any), or a `RefineOptionError`."""
    if joint_limits is None or all(x is None for x in joint_limits):
        return None
    try:
        return planner.Mechanism.from_lengths(linkage, joint_names, joint_limits)
    except planner.MechanismError as exc:
        raise RefineOptionError(str(exc), "joint_limits") from None


def _joint_bounds(mech: planner.Mechanism, path: np.ndarray, slack: float) -> tuple[np.ndarray, np.ndarray]:
    """The joint limits as bounds `lo, hi (n,)` on the raw `theta_i - theta_{i-1}` along `path`
    (the limits are on joint angles wrapped at its first sample), `slack` inside them so that
    the dense samples between the knots keep them too."""
    raw = path[0] - np.roll(path[0], 1)
    offset = mech.joint_angles(path[0]) - raw
    lo = np.array([-np.inf if lim is None else lim[0] + slack for lim in mech.joint_limits]) - offset
    hi = np.array([np.inf if lim is None else lim[1] - slack for lim in mech.joint_limits]) - offset
    return lo, hi


def _limit_excess(mech: planner.Mechanism, path: np.ndarray) -> float:
    """How far (radians) `path (K, n)` goes past its joint limits at worst (0 when it keeps them)."""
    q = mech.joint_angles(path)
    worst = 0.0
    for i, lim in enumerate(mech.joint_limits):
        if lim is not None:
            worst = max(worst, float(np.max(lim[0] - q[:, i])), float(np.max(q[:, i] - lim[1])))
    return worst


def _first_violation(mech: planner.Mechanism, path: np.ndarray) -> str | None:
    """`joint J at sample k: value past limit` for the first sample of `path` past a limit, or None."""
    found = mech.limit_violations(path, 1)
    if not found:
        return None
    v = found[0]
    return f"joint {v['joint']} at sample {v['sample']}: {v['value']:.6g} past {v['limit']:.6g}"


def _keep_joint_limits(mech: planner.Mechanism, original: np.ndarray, final: np.ndarray, status: Status,
                       message: str) -> tuple[np.ndarray, Status, str]:
    """The path to return under joint limits, its status and message (see `refine`)."""
    before = _first_violation(mech, original)
    if before:
        return original, Status.FALLBACK, (f"the input path already leaves the joint limits ({before}); plan a path that "
                                           "keeps them (the planner's completeness is for the mechanism without limits)")
    after = None if final is original else _first_violation(mech, final)
    if after:
        return original, Status.FALLBACK, (f"the smoothed path leaves the joint limits ({after}); the input path, which "
                                           "keeps them, is returned")
    return final, status, message + "; it keeps the joint limits"


def refine(lengths: object, path: object, knots: int | None = None, max_step: float | None = None, *,
           limits: object = None, velocity_weight: float | None = None, time_limit_s: float | None = None,
           max_iter: int | None = None, solver: str | None = None, options: RefineOptions | None = None,
           start: object = None, goal: object = None, joint_limits: Sequence[Sequence[float] | None] | None = None,
           joint_names: Sequence[str] | None = None) -> RefineResult:
    """Smooth `path (K, n)`, a valid motion of the linkage `lengths (n,)`, and time it.

    options: a `RefineOptions` (default: its defaults); knots, max_step, velocity_weight,
        time_limit_s, max_iter, solver, when given, override its fields.
    limits: {"velocity": v, "acceleration": a}, each scalar or `(n,)`, for joint angles; None
        gives a unit-duration parameterisation by arc length.
    start, goal: when given, the path must begin and end there (modulo 2 pi).
    joint_limits: n entries `(lo, hi)` or None on the joint angles (radians, wrapped to
        (-pi, pi] at the path's first sample, `planner.Mechanism`'s convention), with
        `joint_names` for messages. The refined path is returned only if it keeps them; else the
        input path, if it keeps them, as `fallback` with the joint and sample that broke; an input
        path that breaks them is returned as `fallback` saying so.
    Raises a `RefineError` (a ValueError) naming the field for bad input.
    """
    began = time.perf_counter()
    linkage = _linkage(lengths)
    unit = planner.Linkage(linkage.lengths / linkage.total)  # the solvers work on normalised lengths
    L, n = unit.lengths, linkage.n
    opts = (options or RefineOptions()).replace(knots=knots, max_step=max_step, velocity_weight=velocity_weight,
                                                time_limit_s=time_limit_s, max_iter=max_iter, solver=solver)
    bounds = Limits.of(limits).broadcast(n)
    original = _input_path(linkage, path, opts.max_step, start, goal)
    mech = _mechanism(linkage, joint_limits, joint_names)
    N = opts.knots
    metrics: dict = {"smoothness_before": smoothness(original), "max_kink_before": max_kink(original),
                     "knots": N, "iterations": 0, "build_seconds": 0.0, "solve_seconds": 0.0, "cached": False,
                     "solver": "none"}

    final, status, message, solved = original, Status.FALLBACK, "", None
    init = resample(original, N)
    init[1:-1] = unit.project(init[1:-1])
    if n < 4 or np.allclose(original, original[:1]):
        message = "nothing to smooth: the C-space has dimension 0 here or the path does not move"
    else:
        # the solve may use what is left of the limit but a share kept for sampling and timing
        deadline = began + (1.0 - TIMING_SHARE) * opts.time_limit_s
        slack = JOINT_LIMIT_SLACK
        for attempt in range(1, JOINT_LIMIT_ATTEMPTS + 1):
            metrics["solves"] = attempt
            result = solve_knots(unit, init, opts, deadline, None if mech is None else _joint_bounds(mech, original, slack))
            metrics.update(result.metrics)
            solved = result.knots
            if not result.accepted or solved is None:
                message = result.message
                break
            try:
                dense = densify(L, solved, opts.max_step)
                problem = _contract_violation(linkage, dense, opts.max_step, original[[0, -1]])
            except ValueError as exc:
                problem = str(exc)
            if problem is not None:
                message = f"the refined path failed its check ({problem}); the input path is returned"
                break
            final = dense
            status = Status.OPTIMAL if result.optimal else Status.ACCEPTABLE
            message = f"refined: {result.message}"
            excess = 0.0 if mech is None else _limit_excess(mech, dense)
            if excess == 0.0 or time.perf_counter() > deadline:
                break
            slack += 3.0 * excess  # the dense samples bulged past a limit between knots: keep the knots further in
    if mech is not None:
        final, status, message = _keep_joint_limits(mech, original, final, status, message)
        metrics["joint_limits"] = "kept" if not mech.limit_violations(final, 1) else "broken by the input path"
    if status == Status.FALLBACK and not message.startswith("nothing"):
        message = f"fallback: {message}"

    timing = "unit_duration"
    if bounds is None:
        times, vel, acc = unit_duration(final)
    else:
        try:
            times, vel, acc = time_optimal(final, *bounds)
            timing = "topp_ra"
        except (RuntimeError, ValueError) as exc:
            times, vel, acc = unit_duration(final)
            message += f"; timing failed ({exc}), unit-duration times given"
            timing = "unit_duration_after_failure"
    metrics.update(
        closure_residual_max=closure_max(L, final),
        max_step=float(largest_steps(final).max()),
        smoothness_after=smoothness(final),
        max_kink_after=max_kink(final),
        samples=int(final.shape[0]),
        duration=float(times[-1]),
        timing=timing,
        status=status.value,
        seconds=time.perf_counter() - began,
    )
    return RefineResult(status, final, times, vel, acc, metrics, message, solved)


def plan_and_refine(lengths: object, start: object, goal: object, max_step: float | None = None,
                    strategy: str = planner.DEFAULT_STRATEGY, *, options: RefineOptions | None = None,
                    max_samples: int | None = None, **kwargs) -> tuple[planner.PlanResult, RefineResult | None]:
    """Plan with `planner.plan` (within `max_samples`), then refine the path: returns
    `(plan_result, refine_result)`, the latter None when no path exists. Both use the same
    `max_step` (default: the options'); `options` and `kwargs` go to `refine()`."""
    opts = (options or RefineOptions()).replace(max_step=max_step)
    planned = planner.plan(lengths, start, goal, max_step=opts.max_step, strategy=strategy, max_samples=max_samples)
    if not planned.exists:
        return planned, None
    return planned, refine(lengths, planned.path, options=opts, start=start, goal=goal, **kwargs)
