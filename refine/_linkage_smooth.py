"""Smoothing a linkage's motion of two or more inputs (linkages.md section 5, api.md "Linkages"):
a CasADi/Ipopt transcription in the inputs at `N` knots, every joint's position given by the
linkage's own constructions (`Construction.evaluate` on CasADi symbols, then mapped over the
knots), so every knot closes exactly and each dyad keeps the planned orientation (its sign is a
constant of the construction).

- Variables: the inputs at the interior knots `(N - 2) x a`; start and goal are parameters.
- Objective: the squared second differences of the inputs (in radians and longest links) and of
  every joint's position (in longest links), scaled as integrals over unit time.
- Rows: every dyad's discriminant at every interior knot at least a margin (a share of its
  smallest value along the planned path), so the motion stays on the planned assembly, away from
  its dead curves; the inputs' ranges (strokes, joint limits) as bounds.
- Built once per linkage, number of knots and assembly (an LRU bounded in bytes,
  `SMOOTH_CACHE_BYTES`); start, goal and margins are set per request; the request's deadline
  stops Ipopt (`_transcription._Deadline`), and a build that would not fit before it is not begun.

The motion between knots is a cubic spline of the inputs; its dense samples are the
constructions at the spline's inputs, every one exact. A sample whose dyad comes closer to a dead
curve than the margin allows sends the solve round again with the margins doubled
(`MARGIN_ROUNDS`); if that fails the caller keeps the planned path.
"""

from __future__ import annotations

from dataclasses import dataclass
from threading import Lock

import casadi as ca
import numpy as np

from planner import clock
from planner.cache import BytesLRU
from planner.contract import STEP_RTOL
from planner.linkages.construct import Construction, Ops
from planner.linkages.sampling import angle_columns, coordinates, step_sizes, unit_scale

from ._solve import ACCEPTED
from ._transcription import _Deadline

__all__ = ["SmoothedInputs", "smooth_inputs"]

#: A dyad's discriminant is kept above this share of its smallest value along the planned path.
MARGIN_SHARE = 0.5
#: Rounds of doubling the margins after dense samples came too close to a dead curve.
MARGIN_ROUNDS = 3
#: Rounds of halving the dense steps where a coordinate still moves more than `max_step`.
MAX_DENSE_ROUNDS = 40


def _sqrt0(x):
    return ca.sqrt(ca.fmax(x, 0.0))


SYMBOLS = Ops(0.0, _sqrt0, lambda x: x * x, lambda x: 1.0 / x, ca.cos, ca.sin)


@dataclass(frozen=True)
class _Built:
    solver: ca.Function
    knots: int
    inputs: int
    steps: int
    deadline: _Deadline
    busy: Lock


#: Built transcriptions kept per process, by linkage, knots and assembly, least recently used
#: dropped first past this many bytes (`built_bytes`).
SMOOTH_CACHE_BYTES = 256 << 20
#: A built transcription's bytes per knot and point, and its build's seconds per knot and point,
#: on the safe side (measured: the excavator arm, 12 points, 40-70 MB and 1.3-2.1 s at 64-150 knots).
BYTES_PER_KNOT_POINT = 48 << 10
BUILD_SECONDS_PER_KNOT_POINT = 2e-3

_BUILT: BytesLRU[_Built] = BytesLRU(SMOOTH_CACHE_BYTES)


def _build(construction: Construction, knots: int, signs: tuple[int, ...]) -> _Built:
    a = len(construction.linkage.inputs)
    m = len(construction.signed)
    u = ca.SX.sym("u", a)
    pts, deltas = construction.evaluate([u[i] for i in range(a)], [float(s) for s in signs], SYMBOLS)
    moving = [k for k, j in enumerate(construction.linkage.joints) if not j.ground]
    xy = ca.vertcat(*[ca.vertcat(pts[k][0], pts[k][1]) for k in moving]) if moving else ca.SX(0, 1)
    one = ca.Function("one", [u], [xy / construction.longest, ca.vertcat(*deltas) if deltas else ca.SX(0, 1)])
    many = one.map(knots)
    U = ca.SX.sym("U", a, knots - 2)
    ends = ca.SX.sym("ends", a, 2)
    margin = ca.SX.sym("margin", m)
    per = ca.SX.sym("per", m)  # each discriminant's scale, inverted: the rows are of order 1
    full = ca.horzcat(ends[:, 0], U, ends[:, 1])
    scale = np.array([1.0 if i.kind == "crank" else construction.longest for i in construction.linkage.inputs])
    scaled = full / ca.repmat(ca.DM(scale), 1, knots)
    X, D = many(full)
    steps = knots - 1
    d2u = scaled[:, 2:] - 2 * scaled[:, 1:-1] + scaled[:, :-2]
    d2x = X[:, 2:] - 2 * X[:, 1:-1] + X[:, :-2]
    objective = steps ** 3 * (ca.sumsqr(d2u) + ca.sumsqr(d2x))
    g = ca.vec((D[:, 1:-1] - ca.repmat(margin, 1, knots - 2)) * ca.repmat(per, 1, knots - 2)) if m else ca.SX(0, 1)
    nx, ng = a * (knots - 2), int(g.numel())
    deadline = _Deadline(nx, ng, 2 * a + 2 * m)
    options = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.linear_solver": "mumps",
               "ipopt.max_iter": 200, "ipopt.tol": 1e-9, "ipopt.acceptable_tol": 1e-6, "iteration_callback": deadline}
    nlp = {"x": ca.vec(U), "p": ca.vertcat(ca.vec(ends), margin, per), "f": objective, "g": g}
    solver = ca.nlpsol("linkage_smooth", "ipopt", nlp, options)  # type: ignore[arg-type]  # casadi's stubs
    return _Built(solver, knots, a, m, deadline, Lock())


def built_bytes(construction: Construction, knots: int) -> int:
    """The bytes a transcription of `knots` knots of `construction`'s linkage is estimated to hold."""
    return BYTES_PER_KNOT_POINT * knots * len(construction.points)


def build_seconds(construction: Construction, knots: int) -> float:
    """An estimate, on the safe side, of the seconds building that transcription takes."""
    return BUILD_SECONDS_PER_KNOT_POINT * knots * len(construction.points)


def _built(construction: Construction, knots: int, signs: tuple[int, ...]) -> _Built:
    built, _ = _BUILT.get((construction, knots, signs), lambda: _build(construction, knots, signs),
                          lambda _: built_bytes(construction, knots))
    return built


def _cached(construction: Construction, knots: int, signs: tuple[int, ...]) -> bool:
    return (construction, knots, signs) in _BUILT.keys()


@dataclass(frozen=True)
class SmoothedInputs:
    """A smoothed motion: `status` (Ipopt's return status, or why not), the knots' inputs `(N, a)`,
    its dense samples: inputs `U` `(K, a)`, their first and second derivatives in the spline's
    parameter `dU`, `ddU` `(K, a)`, the points `X` `(K, P, 2)` and coordinates `Q` `(K, c)`
    (unwrapped); `iterations`, `solves`; `ok` when the dense samples keep every margin; `bow`
    `(K - 1, a)`: how far each step's inputs bow off their chord, at most."""

    status: str
    knots: np.ndarray
    U: np.ndarray | None
    dU: np.ndarray | None
    ddU: np.ndarray | None
    X: np.ndarray | None
    Q: np.ndarray | None
    iterations: int
    solves: int
    ok: bool
    bow: np.ndarray | None = None


def _resample(U: np.ndarray, Q: np.ndarray, scale: np.ndarray, knots: int) -> np.ndarray:
    """The planned inputs `(K, a)` at `knots` points evenly spaced in the summed joint motion."""
    d = np.abs(np.diff(Q, axis=0)) / scale
    s = np.concatenate([[0.0], np.cumsum(d.sum(axis=1))])
    at = np.linspace(0.0, s[-1], knots)
    return np.column_stack([np.interp(at, s, U[:, i]) for i in range(U.shape[1])])


def _dense(construction: Construction, knots: np.ndarray, signs: np.ndarray, max_step: float):
    """Dense exact samples of the cubic spline of `knots` `(N, a)`: inputs, their derivatives,
    points and coordinates, every coordinate's step within `max_step`."""
    from scipy.interpolate import CubicSpline

    w_knots = np.linspace(0.0, 1.0, knots.shape[0])
    spline = CubicSpline(w_knots, knots, axis=0)
    scale = unit_scale(construction)
    w = np.linspace(0.0, 1.0, 4 * (knots.shape[0] - 1) + 1)
    for _ in range(MAX_DENSE_ROUNDS):
        U = spline(w)
        X, D = construction.positions(U, signs)
        Q = coordinates(construction, U, X)
        big = step_sizes(Q, scale) > max_step * (1.0 - STEP_RTOL)
        if not big.any():
            Q = np.where(angle_columns(construction), np.unwrap(Q, axis=0), Q)
            return w, U, spline(w, 1), spline(w, 2), X, D, Q
        w = np.sort(np.concatenate([w, 0.5 * (w[:-1][big] + w[1:][big])]))
    raise RuntimeError(f"the smoothed motion's samples did not come within max_step = {max_step}")


def smooth_inputs(construction: Construction, U: np.ndarray, Q: np.ndarray, signs: np.ndarray, knots: int,
                  max_step: float, deadline: float) -> SmoothedInputs:
    """The planned motion with inputs `U` `(K, a)`, coordinates `Q` `(K, c)` and fixed sign vector
    `signs` `(m,)` smoothed over `knots` knots, before `deadline` (a `time.perf_counter()` value)."""
    a = U.shape[1]
    sg = tuple(int(x) for x in signs)
    if not _cached(construction, knots, sg) and clock.now() + build_seconds(construction, knots) > deadline:
        return SmoothedInputs(f"time limit: building the transcription of {knots} knots would take about "
                              f"{build_seconds(construction, knots):.2g} s", U[[0, -1]], None, None, None, None, None, 0, 0,
                              False)
    built = _built(construction, knots, sg)
    scale = unit_scale(construction)
    x0 = _resample(U, Q, scale, knots)
    _, D_plan = construction.positions(U, np.asarray(signs, dtype=float))
    margin = MARGIN_SHARE * np.maximum(D_plan.min(axis=0), 0.0) if D_plan.size else np.zeros(0)
    per = 1.0 / np.maximum(D_plan.max(axis=0), 1e-300) if D_plan.size else np.zeros(0)
    L = construction.linkage
    lo = np.array([-np.inf if i.limits is None else i.limits[0] for i in L.inputs])
    hi = np.array([np.inf if i.limits is None else i.limits[1] for i in L.inputs])
    p_ends = np.concatenate([U[0], U[-1]])
    iterations = solves = 0
    status = "not solved"
    knot_inputs = x0
    for _ in range(MARGIN_ROUNDS):
        if clock.now() >= deadline:
            status = "time limit"
            break
        with built.busy:
            built.deadline.arm(deadline)
            try:
                sol = built.solver(x0=x0[1:-1].ravel(), p=np.concatenate([p_ends, margin, per]), lbg=0.0, ubg=np.inf,
                                   lbx=np.tile(lo, knots - 2), ubx=np.tile(hi, knots - 2))
            finally:
                built.deadline.disarm()
            stats = built.solver.stats()
        solves += 1
        iterations += int(stats.get("iter_count", 0))
        status = str(stats.get("return_status"))
        if status not in ACCEPTED:
            break
        inner = np.asarray(sol["x"]).reshape(knots - 2, a)
        knot_inputs = np.vstack([U[:1], inner, U[-1:]])
        w, Ud, dU, ddU, X, D, Qd = _dense(construction, knot_inputs, np.asarray(signs, dtype=float), max_step)
        keeps = (D > 0).all() and (construction.signs_at(X)[0] == np.asarray(signs)).all()
        if keeps:
            # the spline's steps bow off their chords by at most max |u''| h^2 / 8 (u'' is linear on a step)
            bow = np.maximum(np.abs(ddU[:-1]), np.abs(ddU[1:])) * (np.diff(w) ** 2 / 8.0)[:, None]
            return SmoothedInputs(status, knot_inputs, Ud, dU, ddU, X, Qd, iterations, solves, True, bow)
        margin = 2.0 * margin
    return SmoothedInputs(status, knot_inputs, None, None, None, None, None, iterations, solves, False)
