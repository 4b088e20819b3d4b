"""The smoothing NLP: CasADi MX matrix expressions passed to Ipopt, built once per shape.

Variables: the non-base link angles at the interior knots `(n-1, N-2)`, then per knot the
auxiliaries u, v (the two long links' angles) and P, Q (below). Parameters: lengths, base
angle, start and goal, the long-link selectors and sign, the velocity weight, so a second
request of the same shape only sets values. Constraints per knot: closure (2 rows), the
knot-to-knot change of every angle (bounded), the component cross product (kept above a margin
with three long links, inactive otherwise), ties of the auxiliaries, and a margin from singular
configurations: the closure Jacobian's `det(J J^T) = (W^2 - P^2 - Q^2) / 4` with
`P = sum w cos 2 theta`, `Q = sum w sin 2 theta`, `w = l^2` (base excluded). P and Q are tied by
equality rows, so every Hessian block stays diagonal or 2x2; written directly, the determinant
would put a dense n x n block at every knot. Objective: squared second differences plus a small
weight on squared first differences, scaled to approximate integrals over unit time.

`Transcription` owns the layout: the order and sizes of the parameter, variable and row blocks
are stated once in `_build`, and `parameters`, `initial_guess`, `bounds` and `angles` pack and
unpack by name.
"""

from __future__ import annotations

from dataclasses import dataclass
from threading import Lock

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Layout:
    """Named blocks of a flat vector, in order: `blocks` is `((name, size), ...)`."""

    blocks: tuple[tuple[str, int], ...]

    @property
    def size(self) -> int:
        return sum(size for _, size in self.blocks)

    def pack(self, values: dict[str, object]) -> np.ndarray:
        """Concatenate `values[name]` (each broadcast to its block's size) in block order."""
        if set(values) != {name for name, _ in self.blocks}:
            raise KeyError(f"expected blocks {[name for name, _ in self.blocks]}, got {sorted(values)}")
        parts = []
        for name, size in self.blocks:
            arr = np.asarray(values[name], dtype=float).ravel()
            parts.append(np.full(size, float(arr[0])) if arr.size == 1 and size != 1 else arr)
            if parts[-1].size != size:
                raise ValueError(f"block {name!r} needs {size} values, got {arr.size}")
        return np.concatenate(parts)

    def unpack(self, flat: np.ndarray, name: str) -> np.ndarray:
        """The values of block `name` in `flat`."""
        start = 0
        for block, size in self.blocks:
            if block == name:
                return flat[start : start + size]
            start += size
        raise KeyError(name)


@dataclass(frozen=True)
class Transcription:
    """A built solver for `n` links and `knots` knots, with the layout of its vectors."""

    n: int
    knots: int
    solver: ca.Function
    params: Layout
    variables: Layout
    rows: Layout

    def parameters(self, lengths: np.ndarray, start: np.ndarray, goal: np.ndarray, sel_a: np.ndarray,
                   sel_b: np.ndarray, sign: float, weight: float) -> np.ndarray:
        """The parameter vector: `lengths (n,)`, the ends `start, goal (n,)` (base from start),
        the long-link selectors `(n,)`, the component sign and the velocity weight."""
        return self.params.pack({"lengths": lengths, "base": start[0], "start": start[1:], "goal": goal[1:],
                                 "sel_a": sel_a, "sel_b": sel_b, "sign": sign, "weight": weight})

    def initial_guess(self, inner: np.ndarray, lengths: np.ndarray, sel_a: np.ndarray, sel_b: np.ndarray) -> np.ndarray:
        """x0 for interior knots `inner (N-2, n)`: the non-base angles and each knot's u, v, P, Q."""
        w2 = (lengths * lengths)[1:]
        return self.variables.pack({
            "angles": inner[:, 1:], "u": inner @ sel_a, "v": inner @ sel_b,
            "p": np.cos(2 * inner[:, 1:]) @ w2, "q": np.sin(2 * inner[:, 1:]) @ w2,
        })

    def angles(self, x: np.ndarray) -> np.ndarray:
        """Non-base angles `(N-2, n-1)` of the interior knots in a solution `x`."""
        return self.variables.unpack(np.asarray(x, dtype=float).ravel(), "angles").reshape(self.knots - 2, self.n - 1)

    def bounds(self, knot_step: float, cross_min: float, spread_max: float) -> tuple[np.ndarray, np.ndarray]:
        """Row bounds for one request: closure = 0, |step| <= knot_step, cross >= cross_min,
        ties = 0, P^2 + Q^2 <= spread_max."""
        lo = {"closure": 0.0, "step": -knot_step, "cross": cross_min, "tie": 0.0, "spread": -np.inf}
        hi = {"closure": 0.0, "step": knot_step, "cross": np.inf, "tie": 0.0, "spread": spread_max}
        return self.rows.pack(lo), self.rows.pack(hi)  # type: ignore[arg-type]


_CACHE: dict[tuple, Transcription] = {}
_LOCK = Lock()


def _build(n: int, knots: int, max_iter: int, tol: float, time_limit_s: float) -> Transcription:
    m = knots - 2
    params = Layout((("lengths", n), ("base", 1), ("start", n - 1), ("goal", n - 1), ("sel_a", n), ("sel_b", n),
                     ("sign", 1), ("weight", 1)))
    p = {name: ca.MX.sym(name, size) for name, size in params.blocks}
    variables = Layout((("angles", (n - 1) * m), ("u", m), ("v", m), ("p", m), ("q", m)))
    X = ca.MX.sym("x", n - 1, m)  # vec(X) is column-major: knot by knot, as `angles` unpacks
    aux = {name: ca.MX.sym(name, 1, m) for name in ("u", "v", "p", "q")}
    lengths = p["lengths"]

    free = ca.horzcat(p["start"], X, p["goal"])  # (n-1, N)
    theta = ca.vertcat(ca.repmat(p["base"], 1, knots), free)  # (n, N)
    inner = theta[:, 1:-1]
    d1 = free[:, 1:] - free[:, :-1]  # (n-1, N-1)
    d2 = free[:, 2:] - 2 * free[:, 1:-1] + free[:, :-2]
    # the two long links' angles as variables tied by linear rows: sin(v - u) has a 2x2 Hessian,
    # where products of selector sums would make a dense n x n block per knot
    w2 = (lengths * lengths)[1:]
    exprs = {
        "closure": ca.vertcat(ca.vec(ca.mtimes(lengths.T, ca.cos(inner))), ca.vec(ca.mtimes(lengths.T, ca.sin(inner)))),
        "step": ca.vec(d1),
        "cross": ca.vec(p["sign"] * ca.sin(aux["v"] - aux["u"])),
        "tie": ca.vertcat(ca.vec(aux["u"] - ca.mtimes(p["sel_a"].T, inner)),
                          ca.vec(aux["v"] - ca.mtimes(p["sel_b"].T, inner)),
                          ca.vec(aux["p"] - ca.mtimes(w2.T, ca.cos(2 * inner[1:, :]))),
                          ca.vec(aux["q"] - ca.mtimes(w2.T, ca.sin(2 * inner[1:, :])))),
        "spread": ca.vec(aux["p"] * aux["p"] + aux["q"] * aux["q"]),  # <= W^2 - 4 det_min
    }
    rows = Layout(tuple((name, int(expr.numel())) for name, expr in exprs.items()))
    steps = knots - 1
    objective = steps**3 * ca.sumsqr(d2) + p["weight"] * steps * ca.sumsqr(d1)
    x = ca.vertcat(ca.vec(X), *(ca.vec(aux[name]) for name, _ in variables.blocks[1:]))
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
    nlp = {"x": x, "p": ca.vertcat(*(p[name] for name, _ in params.blocks)), "f": objective,
           "g": ca.vertcat(*exprs.values())}
    solver = ca.nlpsol("refine", "ipopt", nlp, options)  # type: ignore[arg-type]  # casadi's stubs want SX
    return Transcription(n, knots, solver, params, variables, rows)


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


def spread(inner: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """P^2 + Q^2 `(N-2,)` at interior knots `inner (N-2, n)` (W^2 - 4 det(J J^T))."""
    w2 = (lengths * lengths)[1:]
    return (np.cos(2 * inner[:, 1:]) @ w2) ** 2 + (np.sin(2 * inner[:, 1:]) @ w2) ** 2
