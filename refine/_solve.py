"""Solving for the knots: the margin-free NLP by the structured Newton solver or Ipopt, then the
margins checked, and Ipopt with margin rows only when the margin-free optimum breaks one.

The margins are those of the old formulation, at every knot: with three long links the
component cross product keeps `component_margin` of its smallest initial value (so the
component cannot change), and `det(J J^T)` keeps `singular_margin` of its smallest initial
value (away from singular configurations). They are rarely active, and their rows and
auxiliaries multiplied Ipopt's iterations by about 5 and the cost of each by about 3.5, so they
are paid for only where needed. Every stage stops at the call's deadline.

The structured solver starts from the optimum of the same problem on a quarter of the knots
(recursively, `_coarse_guess`): the coarse solve costs about 1/16 of a fine iteration per
iteration, and from its interpolated optimum the fine solve needs 2-5 Newton steps instead of
10-25 (bench.refine: 1000 x 200 from 5.4 s to about 1 s, the same optima).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

import planner
from planner import clock

from . import _structured, _transcription
from ._clearance import ClearRows
from ._margins import Margins, knot_step_bound
from ._options import RefineOptions
from ._paths import largest_steps, resample

#: Ipopt endings whose iterate is kept when it passes the checks. "Search direction too
#: small" is Ipopt at machine precision, typically on a path that is already smooth.
ACCEPTED = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Search_Direction_Becomes_Too_Small")
#: The solvers that start with the structured Newton solve (Ipopt answers when it fails).
#: "auto" is among them at every size: bench.refine measured it as fast as Ipopt or faster
#: (0.5-0.8x at 4 x 20 to 40 x 20, 0.24-0.3x at 50 x 100 and 100 x 30, 5-15x at 100 x 100 and
#: beyond), so Ipopt is the reference and the fallback.
AUTO_STRUCTURED = ("auto", "structured")
#: Seconds per link x knot that building Ipopt's transcription takes (measured: 0.96 s at
#: 1000 x 50, 3.1 s at 1000 x 200); a build that cannot finish before the deadline is skipped.
BUILD_SECONDS_PER_ENTRY = 2.5e-5
#: The structured solver first solves on `knots / COARSE_RATIO` knots (at least `COARSE_MIN`)
#: when it has at least `COARSE_FROM` knots and `COARSE_FROM_VARIABLES` free variables (below,
#: its few cheap steps cost less than a coarse level. Measured: 6 x 100 (490 variables) 4-5
#: steps and 7.8 ms without, 8-10 steps and 13 ms with; 20 x 30 (532) 25 ms with, 36 ms
#: without; 12 x 200 30 ms with, 88 ms without).
COARSE_FROM = 20
COARSE_FROM_VARIABLES = 500
COARSE_RATIO = 4
COARSE_MIN = 8


@dataclass
class Solved:
    """What solving gave: `knots (N, n)` closed (None when no solve ran), whether they are a
    converged optimum (`optimal`) or acceptable (`accepted`), a sentence, and metrics."""

    knots: np.ndarray | None = None
    accepted: bool = False
    optimal: bool = False
    message: str = ""
    metrics: dict = field(default_factory=dict)


def _ipopt(linkage: planner.Linkage, init: np.ndarray, start_inner: np.ndarray, opts: RefineOptions,
           bounds: Margins, margins: bool, deadline: float, out: Solved, clear: ClearRows | None = None) -> str | None:
    """Ipopt from `start_inner (N-2, n)`; returns its status (None if skipped), fills `out`. With
    `margins`, the margin rows and, when the request has joint limits, the joint rows; with
    `clear`, the clearance rows."""
    n, knots = linkage.n, init.shape[0]
    joints = margins and bounds.joint_lo is not None
    slots = 0 if clear is None else clear.slots
    key = _transcription.key(n, knots, margins, opts.max_iter, opts.tol, joints, slots)
    if key not in _transcription.cached_keys() and \
            clock.now() + BUILD_SECONDS_PER_ENTRY * n * knots * (1 + slots) > deadline:
        return None
    began = time.perf_counter()
    tr, cached = _transcription.get(n, knots, margins, opts.max_iter, opts.tol, joints, slots)
    out.metrics["build_seconds"] += time.perf_counter() - began
    out.metrics["cached"] = cached
    L = linkage.lengths
    lbg, ubg = tr.bounds(bounds.knot_step, bounds.cross_min, bounds.spread_max, bounds.joint_lo, bounds.joint_hi,
                         None if clear is None else clear.lo)
    params = tr.parameters(L, init[0], init[-1], opts.velocity_weight, bounds.sel_a, bounds.sel_b, bounds.sign,
                           None if clear is None else clear.normals)
    x0 = tr.initial_guess(start_inner, L, bounds.sel_a, bounds.sel_b)
    began = time.perf_counter()
    try:
        x, status, iterations = tr.solve(x0, params, lbg, ubg, deadline)
    except RuntimeError as exc:  # CasADi refuses the problem (bounds it finds ill-posed): no iterate
        out.metrics["ipopt_status"] = f"refused: {str(exc).splitlines()[-1][:200]}"
        return out.metrics["ipopt_status"]
    out.metrics["solve_seconds"] += time.perf_counter() - began
    out.metrics["ipopt_iterations"] += iterations
    out.metrics["iterations"] += iterations
    out.metrics["ipopt_status"] = status
    solved = init.copy()
    solved[1:-1, 1:] = tr.angles(x)
    solved[1:-1] = linkage.project(solved[1:-1])
    out.knots = solved
    out.accepted = status in ACCEPTED
    out.optimal = status == "Solve_Succeeded"
    return status


def _ipopt_failure(status: str, opts: RefineOptions) -> str:
    if status == "User_Requested_Stop":
        return f"Ipopt stopped at the time limit of {opts.time_limit_s:g} s"
    if status == _transcription.WAIT_TIMEOUT:
        return f"the time limit of {opts.time_limit_s:g} s ran out waiting for Ipopt's transcription (another thread had it)"
    if status.startswith("refused: "):
        return f"CasADi refused Ipopt's problem ({status.removeprefix('refused: ')})"
    return f"Ipopt did not converge ({status}) within {opts.max_iter} iterations"


def _coarse_guess(linkage: planner.Linkage, init: np.ndarray, opts: RefineOptions, deadline: float,
                  knot_step: float) -> tuple[np.ndarray, int]:
    """Interior knots `(N-2, n)` to start the structured solve of `init (N, n)` from, and the
    coarse iterations spent: the structured optimum on fewer knots, interpolated (cubic spline
    in the knot index, the objective's time) and projected onto closure, when that coarse solve
    converges and the result keeps `knot_step`; else `init`'s own interior."""
    knots = init.shape[0]
    if knots < COARSE_FROM or (linkage.n - 1) * (knots - 2) < COARSE_FROM_VARIABLES:
        return init[1:-1], 0
    coarse = resample(init, max(COARSE_MIN, round(knots / COARSE_RATIO)))
    coarse[1:-1] = linkage.project(coarse[1:-1])
    coarse_step = knot_step_bound(coarse, opts.knot_step)
    guess, spent = _coarse_guess(linkage, coarse, opts, deadline, coarse_step)
    res = _structured.solve(linkage.lengths, coarse[0], coarse[-1], guess, opts.velocity_weight, coarse_step,
                            opts.tol, opts.max_iter, deadline)
    spent += res.iterations
    if res.outcome != _structured.Outcome.CONVERGED:
        return init[1:-1], spent
    solved = np.vstack([coarse[:1], res.inner, coarse[-1:]])
    fine = CubicSpline(np.linspace(0.0, 1.0, coarse.shape[0]), solved, axis=0)(np.linspace(0.0, 1.0, knots))
    fine[0], fine[-1] = init[0], init[-1]
    fine[1:-1] = linkage.project(fine[1:-1])
    if not (np.all(np.isfinite(fine)) and largest_steps(fine[:, 1:]).max() <= knot_step
            and linkage.residual(fine[1:-1]).max() <= planner.PATH_CLOSURE_TOL):
        return init[1:-1], spent
    return fine[1:-1], spent


def solve_knots(linkage: planner.Linkage, init: np.ndarray, opts: RefineOptions, deadline: float,
                bounds: Margins, margin_rows: bool = False, clear: ClearRows | None = None,
                start_inner: np.ndarray | None = None) -> Solved:
    """Smooth knots from `init (N, n)` (ends fixed, interior closed) before `deadline`, keeping
    `bounds` at the knots: the margins and joint limits by Ipopt's margin (and joint) rows, only
    where the margin-free optimum breaks one, unless `margin_rows` or `opts.margins == "always"`
    asks for them from the start. With `clear` (among obstacles), Ipopt keeps its clearance rows
    (the structured solver has none), from `start_inner (N-2, n)` when given."""
    out = Solved(metrics={"solver": "", "iterations": 0, "structured_iterations": 0, "ipopt_iterations": 0,
                          "build_seconds": 0.0, "solve_seconds": 0.0, "cached": False, "margins": "not needed"})
    L = linkage.lengths
    start_inner = init[1:-1] if start_inner is None else start_inner
    notes: list[str] = []
    if clear is not None:
        notes.append("among obstacles Ipopt solves with clearance rows")
    if opts.margins == "always" or margin_rows:
        status = _ipopt(linkage, init, start_inner, opts, bounds, True, deadline, out, clear)
        out.metrics.update(solver="ipopt with margins", margins=opts.margins if not margin_rows else
                           "enforced: a margin-free optimum's samples broke a margin")
        if status is None:
            out.message = f"no time was left within the time limit of {opts.time_limit_s:g} s to build Ipopt's transcription"
        elif not out.accepted:
            out.message = _ipopt_failure(status, opts)
        else:
            out.message = f"Ipopt with margin rows: {status} in {out.metrics['ipopt_iterations']} iterations"
        return _finish(out, opts)
    if opts.solver in AUTO_STRUCTURED and clear is None:
        began = time.perf_counter()
        guess, coarse_iterations = _coarse_guess(linkage, init, opts, deadline, bounds.knot_step)
        res = _structured.solve(L, init[0], init[-1], guess, opts.velocity_weight, bounds.knot_step,
                                opts.tol, opts.max_iter, deadline)
        out.metrics["solve_seconds"] += time.perf_counter() - began
        out.metrics["coarse_iterations"] = coarse_iterations
        out.metrics["structured_iterations"] = coarse_iterations + res.iterations
        out.metrics["structured_outcome"] = res.outcome.value
        out.metrics["iterations"] += coarse_iterations + res.iterations
        out.knots = np.vstack([init[:1], res.inner, init[-1:]])
        if res.outcome == _structured.Outcome.CONVERGED:
            out.accepted = out.optimal = True
            out.metrics["solver"] = "structured"
            out.message = f"structured Newton converged in {res.iterations} iterations"
        elif res.outcome == _structured.Outcome.TOO_LARGE:
            need = _structured.step_bytes(linkage.n - 1, init.shape[0] - 2, _structured.use_reduced(linkage.n - 1, init.shape[0] - 2))
            notes.append(f"the structured solver's Newton step would hold {need / 2**20:.0f} MiB, past its cap of "
                         f"{_structured.MAX_STEP_BYTES / 2**20:.0f} MiB (NBAR_REFINE_STEP_BYTES)")
        elif res.outcome == _structured.Outcome.TIME_LIMIT:
            notes.append(f"the time limit of {opts.time_limit_s:g} s ran out in the structured solver after "
                         f"{res.iterations} iterations")
        else:
            notes.append(f"the structured solver did not converge ({res.outcome.value}) after {res.iterations} iterations")
            start_inner = res.inner  # closed and within the knot-step bound: a warm start
    if not out.accepted:
        status = _ipopt(linkage, init, start_inner, opts, bounds, False, deadline, out, clear)
        out.metrics["solver"] = "ipopt" if clear is None else "ipopt with clearance rows"
        if status is None:
            notes.append(f"no time was left within the time limit of {opts.time_limit_s:g} s to build Ipopt's transcription")
        elif out.accepted:
            out.message = f"Ipopt {status} in {out.metrics['ipopt_iterations']} iterations"
        else:
            notes.append(_ipopt_failure(status, opts))
    if out.accepted and out.knots is not None:
        broken = bounds.broken(L, out.knots[1:-1])
        if broken is not None:
            out.metrics["margins"] = f"enforced: the margin-free optimum broke {broken}"
            out.accepted = out.optimal = False
            status = _ipopt(linkage, init, init[1:-1], opts, bounds, True, deadline, out, clear)
            out.metrics["solver"] = "ipopt with margins" if clear is None else "ipopt with margins and clearance rows"
            if status is None:
                notes.append(f"the margin-free optimum broke {broken}, and no time was left within the time limit of "
                             f"{opts.time_limit_s:g} s to enforce it")
            elif out.accepted:
                rows = "margin rows" if bounds.joint_lo is None else "margin and joint-limit rows"
                out.message = f"Ipopt with {rows} ({broken} was broken without them): {status}"
            else:
                out.accepted = out.optimal = False
                notes.append(f"with margin rows, {_ipopt_failure(status, opts)}")
    if not out.accepted:
        out.message = "; ".join(notes)
    elif notes:
        out.message += f" ({'; '.join(notes)})"
    return _finish(out, opts)


def _finish(out: Solved, opts: RefineOptions) -> Solved:
    """Record the objective of the knots (comparable across solvers)."""
    if out.knots is not None:
        out.metrics["objective"] = _structured.objective(out.knots[:, 1:], opts.velocity_weight)
    return out
