"""`refine()`: smooth a valid path under loop closure, sample it densely and exactly, time it.

Steps: check the input path and take off its whole turns; resample it to `knots` by arc length
(the initial guess, projected onto closure); solve for the knots (`_solve.solve_knots`: the
structured Newton solver or Ipopt, margins added only where needed); sample densely; check every
sample against the path contract (`planner.check_path`), the margins and the joint limits
(`_margins`), solving again with the knots further in where a sample broke one. Any failure, or
no convergence before the deadline (`time_limit_s` bounds the whole call), gives
`status="fallback"` with the input path made to meet the contract (`_dense.closed_path`):
nothing the planner found is lost. The final path is then timed, or left at unit duration when
the limit leaves no time for TOPP-RA.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

import planner
from planner import clock
from planner.dynamics import Dynamics, Inertia, inverse_dynamics
from planner.loop.geometry import TWO_PI

from ._clearance import Clearing
from ._dense import closed_path, densify
from ._margins import InputDistance, Margins, Shortfall, Tightening, distance
from ._metrics import closure_max, max_kink, smoothness
from ._options import Limits, RefineOptions
from ._paths import largest_steps, resample
from ._solve import solve_knots
from ._timing import active_limits, denser, time_optimal, time_optimal_seconds, unit_duration
from .errors import PathError, RefineError, RefineOptionError

#: Solves per refinement: each further one holds the knots further in where the dense samples
#: between them broke a margin or a joint limit (`_margins.Tightening`; the third kept the
#: six-bar's joint limits).
SOLVES = 5
#: The knots keep at most this share of a joint's range inside each of its limits.
JOINT_SLACK_SHARE = 0.45
#: Whole turns given back to the answer's angles up to this many (an angle of 2^16 turns is
#: known to 6e-11 rad, well inside the closure tolerance); past it the answer keeps the turns
#: taken off, since a float of that size cannot hold a configuration closed to 1e-9.
MAX_TURNS_KEPT = 2**16
#: Share of `time_limit_s` kept for dense sampling and timing after the solve.
TIMING_SHARE = 0.15


class Status(StrEnum):
    """How a refinement ended (equal to its string value)."""

    OPTIMAL = "optimal"
    ACCEPTABLE = "acceptable"
    FALLBACK = "fallback"
    #: limits were given but the times are not a timing under them (TOPP-RA failed, or the time
    #: limit left no room for it): the path is valid, its `times` are unit-duration placeholders
    UNTIMED = "untimed"


@dataclass(frozen=True)
class RefineResult:
    """Answer of `refine()`.

    status: OPTIMAL, ACCEPTABLE (Ipopt's acceptable level) or FALLBACK (the input path,
        valid, returned because the solve or a check failed; `message` says which); UNTIMED
        when `limits` were given and the times are not a timing under them (the smoothing's
        own status is then `metrics["smoothing"]`).
    path: `(K, n)` link angles, unwrapped, base fixed, from the input's first sample (see
        `refine` for angles of more than `MAX_TURNS_KEPT` turns); same guarantees as a planner
        path (the fallback's too).
    times: `(K,)` seconds from the start (unit duration by arc length without limits).
    velocities, accelerations: `(K, n)` of the joint angles (joint i between links i-1 and i).
    metrics: closure_residual_max, max_step, smoothness_before/after, max_kink_before/after
        (radians), solver ("structured", "ipopt", "ipopt with margins" or "none"), iterations
        (of all solvers), structured_iterations, ipopt_iterations, build_seconds (building
        Ipopt's NLP, or looking it up when `cached`), solve_seconds, ipopt_status, margins,
        solves, singularity_min (over the dense samples, `_margins`), singular_floor ("kept",
        "given up" or "not kept: the input path is returned"), seconds (the whole call), ...
    message: what happened, in a sentence.
    knots: `(knots, n)` the last iterate (closed), or None if no solve ran.
    clearance: among obstacles, the path's certified `planner.Clearance` (between samples too).
    dynamics: with `inertia` and `actuated` and a timed answer (TOPP-RA), the inverse dynamics
        along it (`planner.dynamics.Dynamics`: torques `(K, a)`, power `(K, a)`, reactions
        `(K, n, 2)`).
    active: a timed answer's active limits (`refine._timing.active_limits`): runs of samples
        `{"limit": "velocity" | "acceleration" | "torque", "column", "first", "last"}` where a
        joint (or, for torque, an actuated joint's column) is at its limit.
    """

    status: Status
    path: np.ndarray
    times: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    metrics: dict = field(default_factory=dict)
    message: str = ""
    knots: np.ndarray | None = None
    clearance: planner.Clearance | None = None
    dynamics: Dynamics | None = None
    active: tuple[dict, ...] = ()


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


def _certified_input(linkage: planner.Linkage, path: np.ndarray, obstacles: planner.Obstacles,
                     max_step: float) -> np.ndarray:
    """The input `path (K, n)` (closed) certified clear of `obstacles`, with the samples the
    certificate added; a `PathError` naming the contact when it collides."""
    try:
        return planner.check_clearance(linkage, path, obstacles, max_step).path
    except planner.PlannerError as exc:
        raise PathError(f"the input path is not clear of the obstacles: {exc}", "path") from None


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


def _limit_arrays(mech: planner.Mechanism) -> tuple[np.ndarray, np.ndarray]:
    """The joint limits as arrays `lo, hi (n,)` (infinite for a joint without limits)."""
    lo = np.array([-np.inf if lim is None else lim[0] for lim in mech.joint_limits])
    hi = np.array([np.inf if lim is None else lim[1] for lim in mech.joint_limits])
    return lo, hi


def _joint_bounds(mech: planner.Mechanism, path: np.ndarray, slack: float) -> tuple[np.ndarray, np.ndarray]:
    """The joint limits as bounds `lo, hi (n,)` on the raw `theta_i - theta_{i-1}` along `path`
    (the limits are on joint angles wrapped at its first sample), `slack` inside them so that
    the dense samples between the knots keep them too."""
    raw = path[0] - np.roll(path[0], 1)
    offset = mech.joint_angles(path[0]) - raw
    lo, hi = _limit_arrays(mech)
    inside = np.minimum(slack, JOINT_SLACK_SHARE * (hi - lo))  # a narrow range keeps room between its bounds
    return lo + inside - offset, hi - inside - offset


def _joint_shortfall(mech: planner.Mechanism | None, path: np.ndarray) -> Shortfall | None:
    """The sample of `path (K, n)` furthest past a joint limit (radians), or None."""
    if mech is None:
        return None
    q = mech.joint_angles(path)
    lo, hi = _limit_arrays(mech)
    excess = np.maximum(lo - q, q - hi).max(axis=1)
    k = int(np.argmax(excess))
    return Shortfall("joint", k, float(excess[k]), 0.0) if excess[k] > 0 else None


def _first_violation(mech: planner.Mechanism, path: np.ndarray) -> str | None:
    """`joint J at sample k: value past limit` for the first sample of `path` past a limit, or None."""
    found = mech.limit_violations(path, 1)
    if not found:
        return None
    v = found[0]
    return f"joint {v['joint']} at sample {v['sample']}: {v['value']:.6g} past {v['limit']:.6g}"


def whole_turns(path: np.ndarray) -> np.ndarray:
    """The whole turns `(n,)` of each angle of `path[0]` (multiples of 2 pi): `path` less them
    starts in [-pi, pi], where angles carry their full precision."""
    return TWO_PI * np.round(path[0] / TWO_PI)


@dataclass
class _Attempt:
    """What a series of solves gave: the dense `path` (None: fall back), status, message, the last
    `knots`, and the last solve's `bounds`."""

    path: np.ndarray | None
    status: Status
    message: str
    knots: np.ndarray | None
    bounds: Margins | None = None

    @property
    def floor_active(self) -> bool:
        """Whether the singularity floor (not the relative margin) bound the samples."""
        return self.bounds is not None and self.bounds.floor_active


def _solves(linkage: planner.Linkage, unit: planner.Linkage, original: np.ndarray, original_d: InputDistance,
            init: np.ndarray, opts: RefineOptions, mech: planner.Mechanism | None, floor: float, deadline: float,
            limit_at: float, metrics: dict, clearing: Clearing | None = None) -> _Attempt:
    """Solve for the knots of `init (N, n)`, sample densely and check every sample against the
    path contract and the margins; a sample inside a margin or past a joint limit holds the
    knots further in for the next solve, up to `SOLVES` solves. Among obstacles (`clearing`)
    the clearance rows are chosen at the last solve's knots, and a dense path that cannot be
    certified clear widens their slack around it for the next."""
    L = unit.lengths
    tightening = Tightening()
    reason, solved, bounds = "", None, None
    for _ in range(SOLVES):
        metrics["solves"] = metrics.get("solves", 0) + 1
        bounds = Margins.of(unit, init, original, original_d, knot_step=opts.knot_step, singular_margin=opts.singular_margin,
                            component_margin=opts.component_margin, singular_floor=floor, tightening=tightening,
                            joint_bounds=None if mech is None else _joint_bounds(mech, original, tightening.joint))
        rows, warm = None, None
        if clearing is not None and clearing.needed:  # lines at the input's knots first, then at the last solve's
            around = init if clearing.fresh or solved is None else solved
            warm = None if around is init else around[1:-1]
            rows = clearing.rows(around)
        result = solve_knots(unit, init, opts, deadline, bounds, tightening.margin_rows, rows, warm)
        metrics.update(result.metrics)
        solved = result.knots
        if not result.accepted or solved is None:
            return _Attempt(None, Status.FALLBACK, result.message, solved, bounds)
        try:
            dense = densify(L, solved, opts.max_step)
            problem = _contract_violation(linkage, dense, opts.max_step, original[[0, -1]])
        except ValueError as exc:
            problem = str(exc)
        if problem is not None:
            return _Attempt(None, Status.FALLBACK, f"the refined path failed its check ({problem})", solved, bounds)
        if clock.now() > limit_at:
            return _Attempt(None, Status.FALLBACK, f"the time limit of {opts.time_limit_s:g} s ran out while the "
                            "refined path was sampled densely", solved, bounds)
        dense_d = distance(L, dense)
        short = (bounds.shortfall(L, dense, d=dense_d) or bounds.shortfall(L, solved, "knot")
                 or _joint_shortfall(mech, dense))
        metrics["singularity_min"] = float(dense_d.min())
        cleared = None
        if short is None and clearing is not None:
            cleared = clearing.check(dense)
            if cleared is None:
                reason = f"the refined path is not certified clear of the obstacles ({clearing.failure})"
                if clock.now() > deadline:
                    reason += f", and the time limit of {opts.time_limit_s:g} s left no time to solve again"
                    break
                continue
            dense = cleared.path
            metrics["clearance_min"] = cleared.min
        if short is None:
            status = Status.OPTIMAL if result.optimal else Status.ACCEPTABLE
            kept = "" if mech is None else "; it keeps the joint limits"
            clear = "" if cleared is None else f"; certified clear of the obstacles by {cleared.min:.3g}"
            return _Attempt(dense, status, f"refined: {result.message}{kept}{clear}", solved, bounds)
        reason = f"the refined path breaks {short.describe()}"
        if clock.now() > deadline:
            reason += f", and the time limit of {opts.time_limit_s:g} s left no time to solve again"
            break
        tightening = bounds.tightened(tightening, short)
    else:
        reason += f" after {SOLVES} solves, each holding the knots further in"
    return _Attempt(None, Status.FALLBACK, reason, solved, bounds)


def _smooth(linkage: planner.Linkage, unit: planner.Linkage, original: np.ndarray, opts: RefineOptions,
            mech: planner.Mechanism | None, deadline: float, limit_at: float, metrics: dict,
            clearing: Clearing | None = None) -> _Attempt:
    """`_solves` with the singularity floor, then, where the floor bound and could not be kept
    (the C-space does not allow it), with the relative margin alone, saying so."""
    init = resample(original, opts.knots)
    init[1:-1] = unit.project(init[1:-1])
    original_d = InputDistance(unit.lengths, original)
    out = _solves(linkage, unit, original, original_d, init, opts, mech, opts.singular_floor, deadline, limit_at, metrics,
                  clearing)
    if out.path is None and out.floor_active and clock.now() < deadline:
        given_up = f"the singularity floor of {opts.singular_floor:g} could not be kept ({out.message})"
        out = _solves(linkage, unit, original, original_d, init, opts, mech, 0.0, deadline, limit_at, metrics, clearing)
        out.message += f"; {given_up}" if out.path is None else f" ({given_up})"
        metrics["singular_floor"] = "given up"
    else:
        metrics["singular_floor"] = "kept" if out.path is not None else "not kept: the input path is returned"
    return out


def refine(lengths: object, path: object, knots: int | None = None, max_step: float | None = None, *,
           limits: object = None, velocity_weight: float | None = None, time_limit_s: float | None = None,
           max_iter: int | None = None, solver: str | None = None, options: RefineOptions | None = None,
           start: object = None, goal: object = None, joint_limits: Sequence[Sequence[float] | None] | None = None,
           joint_names: Sequence[str] | None = None, obstacles: object = None, clearance: float = 0.0,
           link_width: float = 0.0, inertia: Inertia | None = None, actuated: Sequence[int] | None = None) -> RefineResult:
    """Smooth `path (K, n)`, a valid motion of the linkage `lengths (n,)`, and time it.

    options: a `RefineOptions` (default: its defaults); knots, max_step, velocity_weight,
        time_limit_s, max_iter, solver, when given, override its fields.
    limits: {"velocity": v, "acceleration": a}, each scalar or `(n,)`, for joint angles, and
        optionally "torque", scalar or one per `actuated` joint (with `inertia`); None gives a
        unit-duration parameterisation by arc length.
    inertia, actuated: the mass properties and loads (`planner.dynamics.Inertia`) and the
        joints with motors: a timed answer then carries `dynamics`, and torque limits are kept.
    start, goal: when given, the path must begin and end there (modulo 2 pi).
    joint_limits: n entries `(lo, hi)` or None on the joint angles (radians, wrapped to
        (-pi, pi] at the path's first sample, `planner.Mechanism`'s convention), with
        `joint_names` for messages. The refined path is returned only if every dense sample
        keeps them; else the input path, as `fallback` with the joint and sample that broke; an
        input path that breaks them is returned as `fallback` saying so.
    The solve works on the input less its whole turns, so adding 2 pi k to the input changes
    nothing but the turns of the answer: given back up to `MAX_TURNS_KEPT` (the answer starts at
    the input's first sample exactly), beyond kept off (it starts there modulo 2 pi, each angle
    in [-pi, pi]; metrics["turns"] says which). Every answer's path meets the
    path contract: a fallback's is the input, projected onto closure where a sample does not
    close to `planner.PATH_CLOSURE_TOL` and resampled to `max_step`.
    obstacles: as `planner.plan` takes them (with `clearance` and `link_width`). The input path
        must be certified clear (`planner.check_clearance`); Ipopt then keeps clearance rows at
        the knots (`refine._clearance`), and the refined path is returned only if every dense
        sample is certified clear, between samples too; else the input path, as `fallback`.
        A certified path from the input's start keeps its winding numbers about every obstacle.
        `clearance` on the result is the answer's certified clearance.
    Raises a `RefineError` (a ValueError) naming the field for bad input.
    """
    began = time.perf_counter()
    linkage = _linkage(lengths)
    unit = planner.Linkage(linkage.lengths / linkage.total)  # the solvers work on normalised lengths
    n = linkage.n
    opts = (options or RefineOptions()).replace(knots=knots, max_step=max_step, velocity_weight=velocity_weight,
                                                time_limit_s=time_limit_s, max_iter=max_iter, solver=solver)
    parsed = Limits.of(limits)
    bounds = parsed.broadcast(n)
    torque = _torque_limits(linkage, parsed, inertia, actuated, bounds is not None)
    given = _input_path(linkage, path, opts.max_step, start, goal)
    clearing = None
    if obstacles is not None:
        obs = planner.Obstacles.of(obstacles, clearance, link_width)  # type: ignore[arg-type]
        given = _certified_input(linkage, closed_path(unit.lengths, given, opts.max_step), obs, opts.max_step)
        clearing = Clearing(linkage.lengths, obs, opts.max_step)
    turns = whole_turns(given)
    original = given - turns if turns.any() else given  # exact: each angle less its nearest whole turns
    mech = _mechanism(linkage, joint_limits, joint_names)
    metrics: dict = {"smoothness_before": smoothness(original), "max_kink_before": max_kink(original),
                     "knots": opts.knots, "iterations": 0, "build_seconds": 0.0, "solve_seconds": 0.0,
                     "cached": False, "solver": "none"}
    limit_at = began + opts.time_limit_s
    before = None if mech is None else _first_violation(mech, original)
    moved = max(float((original.max(axis=0) - original[0]).max()), float((original[0] - original.min(axis=0)).max()))
    if n < 4 or moved <= planner.ANGLE_TOL:
        attempt = _Attempt(None, Status.FALLBACK, "nothing to smooth: the C-space has dimension 0 here or the path "
                           "does not move", None)
    elif before:
        attempt = _Attempt(None, Status.FALLBACK, f"the input path already leaves the joint limits ({before}); plan a "
                           "path that keeps them (the planner's completeness is for the mechanism without limits)", None)
    else:
        # the solves may use what is left of the limit but a share kept for sampling and timing
        deadline = began + (1.0 - TIMING_SHARE) * opts.time_limit_s
        attempt = _smooth(linkage, unit, original, opts, mech, deadline, limit_at, metrics, clearing)
    status, message = attempt.status, attempt.message
    keep_turns = bool(np.abs(turns).max() <= MAX_TURNS_KEPT * TWO_PI)
    metrics["turns"] = ("none" if not turns.any() else "kept" if keep_turns else
                        f"taken off (past {MAX_TURNS_KEPT} turns an angle cannot hold the closure tolerance)")
    if attempt.path is not None:
        final = attempt.path + turns if keep_turns and turns.any() else attempt.path
    else:
        kept = given if keep_turns else original  # the input as given, or less its turns
        final = closed_path(unit.lengths, kept, opts.max_step)
        changed = final.shape != kept.shape or not np.array_equal(final, kept)
        adjusted = (f", projected onto closure to {planner.PATH_CLOSURE_TOL:g} and resampled to max_step = "
                    f"{opts.max_step:g}" if changed else "")
        if not message.startswith("nothing"):
            message = f"fallback: {message}; the input path is returned{adjusted}"
        elif changed:
            message += f"; the input path is returned{adjusted}"
    if mech is not None:
        metrics["joint_limits"] = "kept" if not mech.limit_violations(final, 1) else "broken by the input path"

    timing = "unit_duration"
    if torque is not None and bounds is not None:  # see TORQUE_GRID
        final = denser(unit.lengths, final)
        _require_holding(linkage, inertia, actuated, final, torque, joint_names)  # type: ignore[arg-type]
    if bounds is None:
        times, vel, acc = unit_duration(final)
    elif clock.now() + time_optimal_seconds(final.shape[0], n) > limit_at:
        times, vel, acc = unit_duration(final)
        message += (f"; the time limit of {opts.time_limit_s:g} s leaves no time for TOPP-RA on {final.shape[0]} "
                    "samples: unit-duration times given, untimed")
        timing = "unit_duration_after_time_limit"
    else:
        try:
            times, vel, acc = time_optimal(final, *bounds, None if torque is None else (torque_of_joints(linkage, inertia, actuated,
                                                                                                   final[0, 0]), torque))
            timing = "topp_ra"
        except (RuntimeError, ValueError) as exc:
            times, vel, acc = unit_duration(final)
            message += f"; timing failed ({exc}), unit-duration times given"
            timing = "unit_duration_after_failure"
    if bounds is not None and timing != "topp_ra":  # the times are no timing under the limits asked for
        metrics["smoothing"] = status.value
        status = Status.UNTIMED
    metrics.update(
        closure_residual_max=closure_max(unit.lengths, final),
        max_step=float(largest_steps(final).max()),
        smoothness_after=smoothness(final),
        max_kink_after=max_kink(final),
        samples=int(final.shape[0]),
        duration=float(times[-1]),
        timing=timing,
        status=status.value,
        seconds=time.perf_counter() - began,
    )
    cleared = None if clearing is None else planner.check_clearance(linkage, final, clearing.obstacles, opts.max_step)
    if cleared is not None:
        metrics["clearance_min"] = cleared.min
    dynamics: Dynamics | None = None
    active: tuple[dict, ...] = ()
    if inertia is not None and actuated is not None and timing == "topp_ra":
        dynamics = inverse_dynamics(linkage, inertia, final, *_link_rates(vel, acc), actuated)
        metrics["torque_limited"] = torque is not None
    if timing == "topp_ra" and bounds is not None:
        kinds = {"velocity": (vel, bounds[0]), "acceleration": (acc, bounds[1])}
        if dynamics is not None and torque is not None:
            kinds["torque"] = (dynamics.torques, torque)
        active = tuple(active_limits(kinds))
    return RefineResult(status, final, times, vel, acc, metrics, message, attempt.knots, cleared, dynamics, active)


def _link_rates(vel: np.ndarray, acc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Link-angle rates and accelerations `(K, n)` (the base's 0) of joint-angle ones: theta_i =
    theta_0 + the sum of joints 1 .. i."""
    def link(x: np.ndarray) -> np.ndarray:
        out = np.zeros_like(x)
        out[:, 1:] = np.cumsum(x[:, 1:], axis=1)
        return out

    return link(vel), link(acc)


def torque_of_joints(linkage: planner.Linkage, inertia: Inertia | None, actuated: Sequence[int] | None,
               base: float) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """The actuated joints' torques at joint angles, rates and accelerations `(G, n)`."""
    def torque_of(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        theta, _ = _link_rates(q, q)
        theta += base
        rates, acc = _link_rates(qd, qdd)
        return inverse_dynamics(linkage, inertia, theta, rates, acc, actuated).torques  # type: ignore[arg-type]

    return torque_of


def _require_holding(linkage: planner.Linkage, inertia: Inertia, actuated: Sequence[int], path: np.ndarray,
                     limit: np.ndarray, joint_names: Sequence[str] | None) -> None:
    """A `RefineOptionError` at `limits.torque` when gravity and the loads alone need more than
    `limit (a,)` of an actuated joint to hold the mechanism still at some sample of `path (K, n)`:
    no timing can start, stop or creep there. It names the joint, the joint angles where the
    holding torque is largest, and the least limit that holds the whole path."""
    zeros = np.zeros_like(path)
    holding = np.abs(inverse_dynamics(linkage, inertia, path, zeros, zeros, actuated).torques)  # (K, a), NaN where singular
    worst = np.nanmax(np.where(np.isnan(holding), -np.inf, holding), axis=0)
    over = np.flatnonzero(worst > limit)
    if not over.size:
        return
    col = int(over[np.argmax(worst[over] - limit[over])])
    mech = planner.Mechanism.from_lengths(linkage, joint_names)
    name = mech.joint_names[int(actuated[col])]
    k = int(np.nanargmax(np.where(np.isnan(holding[:, col]), -np.inf, holding[:, col])))
    q = mech.joint_angles(path[k])  # wrapped to (-pi, pi]
    where = ", ".join(f"{joint} = {q[i]:.6g} rad ({np.degrees(q[i]):.6g} deg)" for i, joint in enumerate(mech.joint_names))
    raise RefineOptionError(f"`limits.torque` of joint {name!r} is {limit[col]:.6g}, but holding the mechanism still "
                            f"against gravity and the loads needs {worst[col]:.6g} there at {where} (sample {k} of the "
                            f"path): no motion along this path keeps the limit; the least limit that holds it everywhere is "
                            f"{worst[col]:.6g}", "limits.torque")


def _torque_limits(linkage: planner.Linkage, limits: Limits, inertia: Inertia | None, actuated: Sequence[int] | None,
                   timed: bool) -> np.ndarray | None:
    """The torque limits `(a,)`, or None; a `RefineOptionError` when they cannot be kept."""
    if limits.torque is None:
        return None
    if inertia is None or actuated is None:
        raise RefineOptionError("`limits.torque` needs the mechanism's `inertia` and its `actuated` joints", "limits.torque")
    if not timed:
        raise RefineOptionError("`limits.torque` times the motion: give `limits.velocity` and `limits.acceleration` too",
                                "limits.torque")
    return limits.torques(len(actuated))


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
