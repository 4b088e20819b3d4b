"""The smoothing NLP for Ipopt: CasADi MX matrix expressions, built once per shape and kept in an
LRU cache bounded in entries and in bytes.

Two formulations share one objective (squared second differences plus a small weight on squared
first differences, scaled to approximate integrals over unit time) and the closure and
knot-step rows:
- without margins (`margins=False`): the variables are the non-base link angles at the
  interior knots `(n-1, N-2)`, the rows closure (2 per knot) and the knot-to-knot change of
  every angle (bounded). The structured solver (`refine._structured`) solves the same NLP.
- with margins (`margins=True`, used only when the margin-free optimum breaks a margin): per
  knot also the auxiliaries u, v (the two long links' angles) and P, Q, the component cross
  product (kept above a margin with three long links, inactive otherwise), the ties of the
  auxiliaries, and a margin from singular configurations: the closure Jacobian's
  `det(J J^T) = (W^2 - P^2 - Q^2) / 4` with `P = sum w cos 2 theta`, `Q = sum w sin 2 theta`,
  `w = l^2` (base excluded). P and Q are tied by equality rows, so every Hessian block stays
  diagonal or 2x2; written directly, the determinant would put a dense n x n block at every knot.
- with joint rows too (`joints=True`, with margins; used only when the optimum breaks a joint
  limit): every joint angle `theta_i - theta_{i-1}` at every interior knot, bounded per joint
  (infinite bounds for the joints without limits).
- with clearance rows (`slots > 0`, among obstacles): at every interior knot, for every moving
  link and each of `slots` obstacles, both ends of the link kept on the far side of a line
  `a . p >= b` (the parameters `a`, the bounds `b`): with `a` the unit normal between the
  closest points of link and obstacle, both convex, the whole link then keeps clear of the
  obstacle by `b - a . o` (`refine._clearance` chooses the lines; unused slots have `a = 0`).

Parameters (lengths, base angle, start and goal, the long-link selectors and sign, the velocity
weight) are set per request, so a second request of the same shape only sets values. The time
limit is per request too: an iteration callback stops Ipopt at the request's deadline, so it is
not part of the cache key. `Transcription` owns the layout: the order and sizes of the
parameter, variable and row blocks are stated once in `_build`, and `parameters`,
`initial_guess`, `bounds` and `angles` pack and unpack by name.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from threading import Lock
from typing import cast

import casadi as ca
import numpy as np

from planner import clock
from planner.cache import BytesLRU

#: Transcriptions kept per process (least recently used dropped first); NBAR_REFINE_CACHE_SIZE,
#: or `refine.set_cache_size` (the service's workers call it with their setting).
DEFAULT_CACHE_SIZE = int(os.environ.get("NBAR_REFINE_CACHE_SIZE", "8"))
#: ... and at most this many bytes of them (`transcription_bytes`); NBAR_REFINE_CACHE_BYTES.
DEFAULT_CACHE_BYTES = int(os.environ.get("NBAR_REFINE_CACHE_BYTES", str(256 << 20)))
#: `Transcription.solve`'s status when another thread held the transcription until the deadline.
WAIT_TIMEOUT = "Waited_For_Transcription"


@dataclass(frozen=True)
class Layout:
    """Named blocks of a flat vector, in order: `blocks` is `((name, size), ...)`."""

    blocks: tuple[tuple[str, int], ...]

    @property
    def size(self) -> int:
        return sum(size for _, size in self.blocks)

    def pack(self, values: dict[str, object]) -> np.ndarray:
        """Concatenate `values[name]` (each broadcast to its block's size) in block order;
        values of blocks this layout does not have are ignored."""
        missing = [name for name, _ in self.blocks if name not in values]
        if missing:
            raise KeyError(f"no values for blocks {missing}")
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


class _Deadline(ca.Callback):
    """Ipopt's iteration callback: asks it to stop (User_Requested_Stop) when the next iteration,
    taking as long as the longer of the last one and the longest of the last solve that made
    one, would end past `deadline`. (Ipopt's first call comes before its first factorization, so
    a solve's own first interval underestimates an iteration; an earlier solve's iterations do
    not.) A solve overshoots its deadline by less than one iteration's misestimate."""

    def __init__(self, nx: int, ng: int, np_: int) -> None:
        ca.Callback.__init__(self)
        self.nx, self.ng, self.np_ = nx, ng, np_
        self.deadline = self.last = float("inf")
        self.calls, self.longest, self.previous = 0, 0.0, 0.0
        self.construct("deadline", {})

    def arm(self, deadline: float) -> None:
        """Time the solve that starts now against `deadline`."""
        self.deadline, self.last, self.calls, self.longest = deadline, time.perf_counter(), 0, 0.0

    def disarm(self) -> None:
        """End the solve: its longest iteration, if it made one, is the next solve's first estimate."""
        self.deadline = float("inf")
        if self.calls > 1:
            self.previous = self.longest

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        name = ca.nlpsol_out(i)
        size = {"f": 1, "x": self.nx, "lam_x": self.nx, "g": self.ng, "lam_g": self.ng, "p": self.np_, "lam_p": self.np_}
        return ca.Sparsity.dense(size[name], 1) if name in size else ca.Sparsity(0, 0)

    def eval(self, arg):  # casadi types it Sequence[DM]
        now = time.perf_counter()
        iteration, self.last, self.calls = now - self.last, now, self.calls + 1
        if self.calls > 1:  # the first call's interval is Ipopt's set-up, not an iteration
            self.longest = max(self.longest, iteration)
        return [1 if clock.called_off() or now + max(iteration, self.previous) > self.deadline else 0]


@dataclass(frozen=True)
class Transcription:
    """A built solver for `n` links and `knots` knots (with or without margin rows), with the
    layout of its vectors."""

    n: int
    knots: int
    margins: bool
    joints: bool
    slots: int
    solver: ca.Function
    params: Layout
    variables: Layout
    rows: Layout
    deadline: _Deadline = field(repr=False)
    #: One solve at a time: the deadline callback and the solver's stats are the transcription's own.
    busy: Lock = field(default_factory=Lock, repr=False, compare=False)

    def solve(self, x0: np.ndarray, p: np.ndarray, lbg: np.ndarray, ubg: np.ndarray,
              deadline: float) -> tuple[np.ndarray, str, int]:
        """Run Ipopt until it ends or its next iteration would pass `deadline` (a
        `time.perf_counter()` value): the last iterate, Ipopt's return status and its iteration
        count. Concurrent calls (threads) take turns; one that cannot start before `deadline`
        returns `x0` with status `WAIT_TIMEOUT`."""
        if not self.busy.acquire(timeout=max(0.0, deadline - time.perf_counter())):
            return np.asarray(x0, dtype=float), WAIT_TIMEOUT, 0
        try:
            self.deadline.arm(deadline)
            try:
                sol = self.solver(x0=x0, p=p, lbg=lbg, ubg=ubg)
            finally:
                self.deadline.disarm()
            stats = self.solver.stats()
        finally:
            self.busy.release()
        return np.asarray(sol["x"]).ravel(), str(stats.get("return_status")), int(stats.get("iter_count", 0))

    def parameters(self, lengths: np.ndarray, start: np.ndarray, goal: np.ndarray, weight: float,
                   sel_a: np.ndarray | None = None, sel_b: np.ndarray | None = None, sign: float = 0.0,
                   normals: np.ndarray | None = None) -> np.ndarray:
        """The parameter vector: `lengths (n,)`, the ends `start, goal (n,)` (base from start),
        the velocity weight, with margins the long-link selectors `(n,)` and the sign, and with
        clearance rows the lines' normals `(slots, 2, n-1, N-2, 2)` (slot, link end, link 1..n-1,
        interior knot, x/y)."""
        if sel_a is None or sel_b is None:
            sel_a = sel_b = np.zeros(self.n)
        if normals is None:
            normals = np.zeros((self.slots, 2, self.n - 1, self.knots - 2, 2))
        return self.params.pack({"lengths": lengths, "base": start[0], "start": start[1:], "goal": goal[1:],
                                 "sel_a": sel_a, "sel_b": sel_b, "sign": sign, "weight": weight,
                                 "clear_ax": _by_slot(normals[..., 0]), "clear_ay": _by_slot(normals[..., 1])})

    def initial_guess(self, inner: np.ndarray, lengths: np.ndarray, sel_a: np.ndarray | None = None,
                      sel_b: np.ndarray | None = None) -> np.ndarray:
        """x0 for interior knots `inner (N-2, n)`: the non-base angles and, with margins, each
        knot's u, v, P, Q."""
        if not self.margins:
            return self.variables.pack({"angles": inner[:, 1:]})
        assert sel_a is not None and sel_b is not None, "the margin formulation needs the selectors"
        w2 = (lengths * lengths)[1:]
        return self.variables.pack({
            "angles": inner[:, 1:], "u": inner @ sel_a, "v": inner @ sel_b,
            "p": np.cos(2 * inner[:, 1:]) @ w2, "q": np.sin(2 * inner[:, 1:]) @ w2,
        })

    def angles(self, x: np.ndarray) -> np.ndarray:
        """Non-base angles `(N-2, n-1)` of the interior knots in a solution `x`."""
        return self.variables.unpack(np.asarray(x, dtype=float).ravel(), "angles").reshape(self.knots - 2, self.n - 1)

    def bounds(self, knot_step: float, cross_min: float = -1.0, spread_max: float = np.inf,
               joint_lo: np.ndarray | None = None, joint_hi: np.ndarray | None = None,
               clear_lo: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Row bounds for one request: closure = 0, |step| <= knot_step and, with margins,
        cross >= cross_min, ties = 0, P^2 + Q^2 <= spread_max; with joint rows, `joint_lo <=
        theta_i - theta_{i-1} <= joint_hi` `(n,)` at every knot; with clearance rows, `a . p >=
        clear_lo` `(slots, 2, n-1, N-2)` (-inf for an unused slot)."""
        m = self.knots - 2
        clear = np.full((self.slots, 2, self.n - 1, m), -np.inf) if clear_lo is None else clear_lo
        lo = {"closure": 0.0, "step": -knot_step, "cross": cross_min, "tie": 0.0, "spread": -np.inf,
              "joint": np.tile(np.full(self.n, -np.inf) if joint_lo is None else joint_lo, m),
              "clear": _by_slot(clear)}
        hi = {"closure": 0.0, "step": knot_step, "cross": np.inf, "tie": 0.0, "spread": spread_max,
              "joint": np.tile(np.full(self.n, np.inf) if joint_hi is None else joint_hi, m), "clear": np.inf}
        return self.rows.pack(lo), self.rows.pack(hi)


def _by_slot(values: np.ndarray) -> np.ndarray:
    """`(slots, 2, n-1, N-2)` values in the order of the clearance rows and parameters: slot by
    slot, link end by link end, each `(n-1, N-2)` block column-major (knot by knot)."""
    return np.asarray(values, dtype=float).transpose(0, 1, 3, 2).ravel()


def _build(n: int, knots: int, margins: bool, joints: bool, max_iter: int, tol: float, slots: int = 0) -> Transcription:
    m = knots - 2
    blocks = [("lengths", n), ("base", 1), ("start", n - 1), ("goal", n - 1), ("weight", 1)]
    if margins:
        blocks += [("sel_a", n), ("sel_b", n), ("sign", 1)]
    if slots:
        blocks += [("clear_ax", slots * 2 * (n - 1) * m), ("clear_ay", slots * 2 * (n - 1) * m)]
    params = Layout(tuple(blocks))
    p = {name: ca.MX.sym(name, size) for name, size in params.blocks}
    aux_names = ("u", "v", "p", "q") if margins else ()
    variables = Layout((("angles", (n - 1) * m),) + tuple((name, m) for name in aux_names))
    X = ca.MX.sym("x", n - 1, m)  # vec(X) is column-major: knot by knot, as `angles` unpacks
    aux = {name: ca.MX.sym(name, 1, m) for name in aux_names}
    lengths = p["lengths"]

    free = ca.horzcat(p["start"], X, p["goal"])  # (n-1, N)
    theta = ca.vertcat(ca.repmat(p["base"], 1, knots), free)  # (n, N)
    inner = theta[:, 1:-1]
    d1 = free[:, 1:] - free[:, :-1]  # (n-1, N-1)
    d2 = free[:, 2:] - 2 * free[:, 1:-1] + free[:, :-2]
    exprs = {
        "closure": ca.vertcat(ca.vec(ca.mtimes(lengths.T, ca.cos(inner))), ca.vec(ca.mtimes(lengths.T, ca.sin(inner)))),
        "step": ca.vec(d1),
    }
    if margins:
        # the two long links' angles as variables tied by linear rows: sin(v - u) has a 2x2
        # Hessian, where products of selector sums would make a dense n x n block per knot
        w2 = (lengths * lengths)[1:]
        exprs["cross"] = ca.vec(p["sign"] * ca.sin(aux["v"] - aux["u"]))
        exprs["tie"] = ca.vertcat(ca.vec(aux["u"] - ca.mtimes(p["sel_a"].T, inner)),
                                  ca.vec(aux["v"] - ca.mtimes(p["sel_b"].T, inner)),
                                  ca.vec(aux["p"] - ca.mtimes(w2.T, ca.cos(2 * inner[1:, :]))),
                                  ca.vec(aux["q"] - ca.mtimes(w2.T, ca.sin(2 * inner[1:, :]))))
        exprs["spread"] = ca.vec(aux["p"] * aux["p"] + aux["q"] * aux["q"])  # <= W^2 - 4 det_min
    if joints:  # joint i between links i-1 and i, knot by knot (vec is column-major)
        exprs["joint"] = ca.vec(inner - ca.vertcat(inner[n - 1, :], inner[: n - 1, :]))
    if slots:  # joints p_1 .. p_{n-1} as prefix sums of the link vectors; p_n = p_0 = 0
        prefix = ca.DM(np.tril(np.ones((n - 1, n))))
        px = ca.mtimes(prefix, ca.repmat(lengths, 1, m) * ca.cos(inner))
        py = ca.mtimes(prefix, ca.repmat(lengths, 1, m) * ca.sin(inner))
        zero = ca.DM.zeros(1, m)
        ends = ((px, py), (ca.vertcat(px[1:, :], zero), ca.vertcat(py[1:, :], zero)))  # link i: p_i, p_{i+1}
        size = (n - 1) * m
        rows_c = []
        for slot in range(slots):
            for e, (ex, ey) in enumerate(ends):
                at = (2 * slot + e) * size
                ax = ca.reshape(p["clear_ax"][at : at + size], n - 1, m)
                ay = ca.reshape(p["clear_ay"][at : at + size], n - 1, m)
                rows_c.append(ca.vec(ax * ex + ay * ey))
        exprs["clear"] = ca.vertcat(*rows_c)
    rows = Layout(tuple((name, int(expr.numel())) for name, expr in exprs.items()))
    steps = knots - 1
    objective = steps**3 * ca.sumsqr(d2) + p["weight"] * steps * ca.sumsqr(d1)
    x = ca.vertcat(ca.vec(X), *(ca.vec(aux[name]) for name in aux_names))
    deadline = _Deadline(variables.size, rows.size, params.size)
    options = {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.linear_solver": "mumps",
        "ipopt.mumps_pivot_order": 0,  # AMD (refine-notes.md: 1.1-2.8x faster at n >= 100)
        "ipopt.constr_mult_init_max": 0,
        "ipopt.max_iter": max_iter,
        "ipopt.tol": tol,
        "ipopt.constr_viol_tol": tol,  # Ipopt's default (1e-4) would let the margin rows slip
        "ipopt.acceptable_tol": max(tol * 1e3, 1e-6),
        "iteration_callback": deadline,
    }
    if slots:  # the clearance rows' many small products evaluate faster as SX (six-bar x 100: 1.2x)
        options["expand"] = True
    if not margins:
        # the initial guess is feasible and the knot-step bounds far from active: a small barrier
        # parameter from the start saves Ipopt 2-3 of its ~8 iterations (6 x 100: 14.2 -> 10.6 ms,
        # the same optima); with margin rows, which may start near their bounds, the default stays
        options["ipopt.mu_init"] = 1e-5
    nlp = {"x": x, "p": ca.vertcat(*(p[name] for name, _ in params.blocks)), "f": objective,
           "g": ca.vertcat(*exprs.values())}
    solver = ca.nlpsol("refine", "ipopt", nlp, options)  # type: ignore[arg-type]  # casadi's stubs want SX
    return Transcription(n, knots, margins, joints, slots, solver, params, variables, rows, deadline)


#: Bytes a built transcription holds per link x knot, and at least (measured: 0.6-1.0 kB per
#: cell from 6 x 64 to 1000 x 50; casadi's first build also loads about 9 MB of its own).
BYTES_PER_CELL = 1024
BYTES_MIN = 1 << 20


def transcription_bytes(tr: Transcription) -> int:
    """The bytes `tr` is estimated to hold (`BYTES_PER_CELL` per link x knot, once more per
    clearance slot)."""
    return max(BYTES_MIN, BYTES_PER_CELL * tr.n * tr.knots * (1 + tr.slots))


class _Cache:
    """Transcriptions by key, least recently used dropped first past `size` entries or
    `max_bytes` (`transcription_bytes`)."""

    def __init__(self, size: int, max_bytes: int) -> None:
        self.size = size
        self.entries: BytesLRU[Transcription] = BytesLRU(max_bytes)

    def get(self, key: tuple) -> tuple[Transcription, bool]:
        with self.entries.lock:
            tr, cached = self.entries.get(key, lambda: _build(*key), transcription_bytes)
            self.trim()
            return tr, cached

    def trim(self) -> None:
        with self.entries.lock:
            while len(self.entries.items) > self.size:
                _, (_, cost) = self.entries.items.popitem(last=False)
                self.entries.bytes -= cost


_CACHE = _Cache(DEFAULT_CACHE_SIZE, DEFAULT_CACHE_BYTES)


def set_cache_size(size: int, max_bytes: int | None = None) -> None:
    """Keep at most `size` (>= 1) transcriptions per process, and at most `max_bytes` of them
    when given (NBAR_REFINE_CACHE_SIZE and NBAR_REFINE_CACHE_BYTES set the defaults at import)."""
    if int(size) < 1:
        raise ValueError(f"the cache size must be at least 1, got {size!r}")
    if max_bytes is not None and int(max_bytes) < 0:
        raise ValueError(f"the cache's bytes must be at least 0, got {max_bytes!r}")
    with _CACHE.entries.lock:
        _CACHE.size = int(size)
        _CACHE.trim()
        _CACHE.entries.shrink(_CACHE.entries.max_bytes if max_bytes is None else int(max_bytes))


def cached_keys() -> list[tuple]:
    """The keys `(n, knots, margins, joints, max_iter, tol, slots)` in the cache, least recently used first."""
    return [cast(tuple, key) for key in _CACHE.entries.keys()]


def key(n: int, knots: int, margins: bool, max_iter: int, tol: float, joints: bool = False, slots: int = 0) -> tuple:
    """The cache key of a transcription (`get`)."""
    return (int(n), int(knots), bool(margins or joints), bool(joints), int(max_iter), float(tol), int(slots))


def get(n: int, knots: int, margins: bool, max_iter: int, tol: float, joints: bool = False,
        slots: int = 0) -> tuple[Transcription, bool]:
    """The transcription for this shape and these solver options (what changes the built NLP,
    never a time limit), built on first use; returns it and whether it came from the cache.
    Joint rows come only with margin rows (`joints` implies `margins`); `slots` obstacles per
    link and knot get clearance rows."""
    return _CACHE.get(key(n, knots, margins, max_iter, tol, joints, slots))

