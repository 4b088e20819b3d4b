"""The smoothing NLP: CasADi MX matrix expressions passed to Ipopt, built once per shape.

Variables: the non-base link angles at the interior knots `(n-1, N-2)`. Parameters: lengths,
base angle, start and goal, the long-link selectors and sign, the velocity weight, so a second
request of the same shape only sets values. Constraints per knot: closure (2 rows), the
knot-to-knot change of every angle (bounded), the component cross product (kept above a margin
with three long links, inactive otherwise), and a margin from singular configurations: the
closure Jacobian's `det(J J^T) = (W^2 - P^2 - Q^2) / 4` with `P = sum w cos 2 theta`,
`Q = sum w sin 2 theta`, `w = l^2` (base excluded). P and Q are auxiliary variables (one each
per knot) tied by equality rows, so every Hessian block stays diagonal or 2x2; written
directly, the determinant would put a dense n x n block at every knot. Objective: squared second differences plus a small weight on
squared first differences, scaled to approximate integrals over unit time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from threading import Lock

import casadi as ca
import numpy as np


@dataclass
class Transcription:
    """A built solver for `n` links and `N` knots; `build_seconds` is what building took."""

    n: int
    knots: int
    solver: ca.Function
    lbg: np.ndarray
    ubg: np.ndarray
    build_seconds: float
    rows: dict = field(default_factory=dict)


_CACHE: dict[tuple, Transcription] = {}
_LOCK = Lock()


def _build(n: int, knots: int, max_iter: int, tol: float, time_limit_s: float) -> Transcription:
    began = time.perf_counter()
    m = knots - 2
    X = ca.MX.sym("x", n - 1, m)
    lengths = ca.MX.sym("lengths", n)
    base = ca.MX.sym("base")
    start = ca.MX.sym("start", n - 1)
    goal = ca.MX.sym("goal", n - 1)
    sel_a = ca.MX.sym("sel_a", n)
    sel_b = ca.MX.sym("sel_b", n)
    sign = ca.MX.sym("sign")
    weight = ca.MX.sym("weight")
    params = ca.vertcat(lengths, base, start, goal, sel_a, sel_b, sign, weight)

    free = ca.horzcat(start, X, goal)  # (n-1, N)
    theta = ca.vertcat(ca.repmat(base, 1, knots), free)  # (n, N)
    inner = theta[:, 1:-1]
    c, s = ca.cos(inner), ca.sin(inner)
    closure_x = ca.mtimes(lengths.T, c)  # (1, m)
    closure_y = ca.mtimes(lengths.T, s)
    d1 = free[:, 1:] - free[:, :-1]  # (n-1, N-1)
    d2 = free[:, 2:] - 2 * free[:, 1:-1] + free[:, :-2]
    # the two long links' angles as variables tied by linear rows: sin(v - u) has a 2x2 Hessian,
    # where products of selector sums would make a dense n x n block per knot
    aux_u = ca.MX.sym("aux_u", 1, m)
    aux_v = ca.MX.sym("aux_v", 1, m)
    tie_u = aux_u - ca.mtimes(sel_a.T, inner)
    tie_v = aux_v - ca.mtimes(sel_b.T, inner)
    cross = sign * ca.sin(aux_v - aux_u)
    aux_p = ca.MX.sym("aux_p", 1, m)
    aux_q = ca.MX.sym("aux_q", 1, m)
    w2 = (lengths * lengths)[1:]
    tie_p = aux_p - ca.mtimes(w2.T, ca.cos(2 * inner[1:, :]))
    tie_q = aux_q - ca.mtimes(w2.T, ca.sin(2 * inner[1:, :]))
    spread = aux_p * aux_p + aux_q * aux_q  # <= W^2 - 4 det_min
    steps = knots - 1
    objective = steps**3 * ca.sumsqr(d2) + weight * steps * ca.sumsqr(d1)
    g = ca.vertcat(ca.vec(closure_x), ca.vec(closure_y), ca.vec(d1), ca.vec(cross),
                   ca.vec(tie_u), ca.vec(tie_v), ca.vec(tie_p), ca.vec(tie_q), ca.vec(spread))
    x = ca.vertcat(ca.vec(X), ca.vec(aux_u), ca.vec(aux_v), ca.vec(aux_p), ca.vec(aux_q))
    options = {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.linear_solver": "mumps",
        "ipopt.mumps_pivot_order": 0,  # AMD (refine-notes.md: 1.1-2.8x faster at n >= 100)
        "ipopt.constr_mult_init_max": 0,
        "ipopt.max_iter": max_iter,
        "ipopt.tol": tol,
        "ipopt.acceptable_tol": max(tol * 1e3, 1e-6),
        "ipopt.max_wall_time": time_limit_s,
    }
    solver = ca.nlpsol("refine", "ipopt", {"x": x, "p": params, "f": objective, "g": g}, options)
    rows = {"closure": 2 * m, "step": (n - 1) * (knots - 1), "cross": m, "tie": 4 * m, "spread": m}
    total = sum(rows.values())
    return Transcription(n, knots, solver, np.zeros(total), np.zeros(total),
                         time.perf_counter() - began, rows)


def get(n: int, knots: int, max_iter: int, tol: float, time_limit_s: float) -> tuple[Transcription, bool]:
    """The transcription for this shape and these solver options, built on first use; returns it
    and whether it came from the cache."""
    key = (n, knots, max_iter, tol, time_limit_s)
    with _LOCK:
        if key in _CACHE:
            return _CACHE[key], True
        tr = _build(n, knots, max_iter, tol, time_limit_s)
        _CACHE[key] = tr
        return tr, False


def bounds(tr: Transcription, knot_step: float, cross_min: float, spread_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Row bounds for one request: closure = 0, |step| <= knot_step, cross >= cross_min,
    ties = 0, P^2 + Q^2 <= spread_max."""
    r = tr.rows
    lbg = np.concatenate([np.zeros(r["closure"]), np.full(r["step"], -knot_step),
                          np.full(r["cross"], cross_min), np.zeros(r["tie"]), np.full(r["spread"], -np.inf)])
    ubg = np.concatenate([np.zeros(r["closure"]), np.full(r["step"], knot_step),
                          np.full(r["cross"], np.inf), np.zeros(r["tie"]), np.full(r["spread"], spread_max)])
    return lbg, ubg


def initial_guess(inner: np.ndarray, lengths: np.ndarray, sel_a: np.ndarray, sel_b: np.ndarray) -> np.ndarray:
    """x0 for interior knots `inner (N-2, n)`: the non-base angles, then u, v, P, Q per knot."""
    w2 = (lengths * lengths)[1:]
    p = np.cos(2 * inner[:, 1:]) @ w2
    q = np.sin(2 * inner[:, 1:]) @ w2
    return np.concatenate([inner[:, 1:].ravel(), inner @ sel_a, inner @ sel_b, p, q])


def spread(inner: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """P^2 + Q^2 `(N-2,)` at interior knots (W^2 - 4 det(J J^T))."""
    w2 = (lengths * lengths)[1:]
    return (np.cos(2 * inner[:, 1:]) @ w2) ** 2 + (np.sin(2 * inner[:, 1:]) @ w2) ** 2
