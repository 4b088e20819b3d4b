"""A structure-exploiting Newton (SQP) solve of the smoothing NLP without margin rows.

The NLP (the same as the closure-only Ipopt transcription): minimise
`f(X) = s^3 |D2 F|^2 + w s |D1 F|^2` over the non-base angles `X (m, n')` of the interior
knots (`F` is `X` with start and goal as first and last rows, `s = N - 1`, `n' = n - 1`),
subject to closure at every interior knot, `c_k(X) = sum_i l_i (cos, sin) theta_ik = 0`, and
`|F[k+1] - F[k]| <= knot_step`.

Its KKT matrix has the structure acados, HPIPM and Fatrop exploit in optimal control, here in
its simplest form: the objective's Hessian is one pentadiagonal `Q (m, m)` per link, the
closure rows' curvature adds a diagonal per link, and links couple only through the 2 closure
rows of each knot. So each Newton step eliminates every link's banded block
`W_j = Q + diag(h_j)` and solves a dense `2m x 2m` system on the closure multipliers:

    S lam+ = c - A W^-1 g,    S = sum_j A_j W_j^-1 A_j^T,    dX_j = -W_j^-1 (g_j + A_j^T lam+)

`S[(k, a), (l, b)] = sum_j A_j[a, k] (W_j^-1)[k, l] A_j[b, l]` needs every `W_j^-1`, computed
from a banded LDL^T by the Takahashi recurrence row by row and folded into S as it appears
(O(n' m^2) work, O(n' m) memory per step), or by a batched dense inverse where that is
cheaper (few links). Non-positive pivots
get a per-link shift (inertia correction). Iterates stay on the constraint manifold: every
trial point is projected onto exact closure (`planner.project_closure`), and a backtracking
line search on `f` keeps the knot-step bound. Converged when the reduced gradient
`g + A^T lam_ls` (least-squares multipliers, 2 x 2 per knot) is below `tol` relative to `|g|`,
or below its rounding floor `|Q|_inf eps max|F|`: angles of size `|F|` are known to `eps |F|`
(every iterate is projected onto closure in floating point), and the gradient moves by `|Q|`
per unit of angle, `32 s^3` (measured: a plateau at 1.0-1.8e-9 against a floor of 2.3e-9 at
300 x 300, so a `tol` of 1e-9 is out of reach there).

With few links against many knots the other elimination is cheaper (`_Reduced`): closure at
knot k involves only that knot's angles, so a null-space basis `Z_k (n', n'-2)` of its 2 rows
(QR of `A_k^T`) turns the step into a banded positive definite system on `(n'-2)` values per
knot (`Z^T (Q + diag h) Z`, block-pentadiagonal: half-bandwidth `3 (n'-2) - 1`). Its Cholesky
factorisation both solves and is the inertia test (it succeeds exactly when the KKT matrix has
the right inertia), O(m (n'-2)^3) per step instead of O(n' m^2 + m^3). It runs knot by knot in
the compiled core (`planner._core.null_bases`, `reduced_step`), numpy's QR and LAPACK's banded
Cholesky its reference.
"""

from __future__ import annotations

import functools
import os
import time
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import scipy.linalg

import planner
from planner import clock
from planner.cache import bytes_lru
from planner.core import kernels

from ._paths import largest_steps

#: Use batched dense inverses when links x knots^3 is at most this (no Python loop over knots).
DENSE_FLOPS = 3e7
#: The most bytes a Newton step may hold (`step_bytes`); past it the solve does not start
#: (Outcome.TOO_LARGE, and Ipopt answers). NBAR_REFINE_STEP_BYTES.
MAX_STEP_BYTES = int(os.environ.get("NBAR_REFINE_STEP_BYTES", str(512 << 20)))
#: Line search: halvings before the step is given up, and the sufficient-decrease constant.
MAX_HALVINGS = 30
ARMIJO = 1e-4


class Outcome(StrEnum):
    """How a structured solve ended."""

    CONVERGED = "converged"
    MAX_ITER = "max_iter"
    TIME_LIMIT = "time_limit"
    STALLED = "stalled"
    TOO_LARGE = "too_large"


@dataclass(frozen=True)
class StructuredResult:
    """inner: `(m, n)` interior knots (base included, closed); outcome; iterations; objective
    `f` at `inner`; stationarity: the final relative reduced gradient; shifts: Newton steps that
    needed an inertia correction."""

    inner: np.ndarray
    outcome: Outcome
    iterations: int
    objective: float
    stationarity: float
    shifts: int


@bytes_lru(64 << 20)
def _hessian(knots: int, weight: float) -> np.ndarray:
    """`Q (m, m)`: the objective's Hessian with respect to one link's interior angles
    (pentadiagonal, written band by band: no temporaries of its size)."""
    s, m = knots - 1, knots - 2
    a, b = 2.0 * s**3, 2.0 * weight * s  # Q = a D2^T D2 + b D1^T D1 on the interior columns
    q = np.zeros((m, m))
    i = np.arange(m)
    q[i, i] = 6.0 * a + 2.0 * b
    if m >= 1:  # the first and last rows see fewer second differences
        q[0, 0] = q[-1, -1] = 5.0 * a + 2.0 * b
    if m == 1:
        q[0, 0] = 4.0 * a + 2.0 * b
    q[i[:-1], i[1:]] = q[i[1:], i[:-1]] = -4.0 * a - b
    q[i[:-2], i[2:]] = q[i[2:], i[:-2]] = a
    q.setflags(write=False)
    return q


def objective(free: np.ndarray, weight: float) -> float:
    """`f` of the free angles `F (N, n')` (ends included)."""
    s = free.shape[0] - 1
    d1 = np.diff(free, axis=0)
    d2 = np.diff(free, n=2, axis=0)
    return float(s**3 * np.sum(d2 * d2) + weight * s * np.sum(d1 * d1))


def _gradient(free: np.ndarray, weight: float) -> np.ndarray:
    """`df/dX (m, n')` at the free angles `F (N, n')`."""
    s = free.shape[0] - 1
    d1 = np.diff(free, axis=0)
    d2 = np.diff(free, n=2, axis=0)
    r = np.zeros_like(free)
    r[:-2] += d2
    r[1:-1] -= 2.0 * d2
    r[2:] += d2
    r *= 2.0 * s**3
    t = np.zeros_like(free)
    t[:-1] -= d1
    t[1:] += d1
    r += 2.0 * weight * s * t
    return r[1:-1]


class _Singular(Exception):
    """A block of the Newton system is (nearly) singular at this shift."""


class _Blocks:
    """The per-link blocks `W_j = Q + diag(h_j) + shift I` (h: `(n', m)`), factored, with solves
    and the Schur complement on the closure multipliers. `negative` counts the negative
    eigenvalues of all blocks together (the pivots of their LDL^T); raises `_Singular` when a
    pivot nearly vanishes."""

    def __init__(self, q: np.ndarray, h: np.ndarray, shift: float) -> None:
        self.links, self.m = h.shape
        self.dense = self.links * self.m**3 <= DENSE_FLOPS
        floor = 1e-13 * float(np.abs(np.diag(q)).max())
        main = np.diag(q)[None, :] + h + shift
        if not np.all(np.isfinite(main)):
            raise _Singular("non-finite curvature")
        if self.dense:
            w = np.broadcast_to(q, (self.links, self.m, self.m)).copy()
            w[:, np.arange(self.m), np.arange(self.m)] = main
            try:
                np.linalg.cholesky(w)
                self.negative = 0
            except np.linalg.LinAlgError:
                eig = np.linalg.eigvalsh(w)
                if np.abs(eig).min() <= floor:
                    raise _Singular("a block is singular") from None
                self.negative = int((eig < 0).sum())
            self.inverse = np.linalg.inv(w)
            return
        # banded LDL^T, all links at once: W[k, k-1] and W[k, k-2] are Q's (the same for all)
        m = self.m
        q1 = np.diag(q, -1)
        q2 = np.diag(q, -2)
        dd = np.empty((self.links, m))
        l1 = np.zeros((self.links, m))
        l2 = np.zeros((self.links, m))
        for k in range(m):
            d = main[:, k].copy()
            if k >= 2:
                with np.errstate(divide="ignore", invalid="ignore"):
                    l2[:, k] = q2[k - 2] / dd[:, k - 2]
                d -= l2[:, k] ** 2 * dd[:, k - 2]
            if k >= 1:
                acc = q1[k - 1] - (l2[:, k] * l1[:, k - 1] * dd[:, k - 2] if k >= 2 else 0.0)
                with np.errstate(divide="ignore", invalid="ignore"):
                    l1[:, k] = acc / dd[:, k - 1]
                d -= l1[:, k] ** 2 * dd[:, k - 1]
            dd[:, k] = d
        with np.errstate(invalid="ignore"):
            if not np.abs(dd).min() > floor:  # also catches NaN, after a vanishing pivot
                raise _Singular("a pivot vanishes")
        self.dd, self.l1, self.l2 = dd, l1, l2
        self.negative = int((dd < 0).sum())

    def solve(self, b: np.ndarray) -> np.ndarray:
        """`W_j^-1 b_j` for every link: `b` and the result are `(n', m)`."""
        if self.dense:
            return np.einsum("jkl,jl->jk", self.inverse, b)
        m = self.m
        z = np.array(b, dtype=float, copy=True)
        l1, l2, dd = self.l1, self.l2, self.dd
        for k in range(1, m):
            z[:, k] -= l1[:, k] * z[:, k - 1]
            if k >= 2:
                z[:, k] -= l2[:, k] * z[:, k - 2]
        z /= dd
        for k in range(m - 2, -1, -1):
            z[:, k] -= l1[:, k + 1] * z[:, k + 1]
            if k + 2 < m:
                z[:, k] -= l2[:, k + 2] * z[:, k + 2]
        return z

    def schur(self, ax: np.ndarray, ay: np.ndarray) -> np.ndarray:
        """`S (2m, 2m)` ordered (x rows of all knots, then y rows): `sum_j A_j W_j^-1 A_j^T`,
        with `A_j` from the columns `ax[j]`, `ay[j]` (both link-major `(n', m)`).

        Banded blocks: the rows of every `W_j^-1` come last to first from the Takahashi
        recurrence (row k from rows k+1 and k+2, so only two rows are kept: O(n' m) memory),
        and each row is folded into S as it appears (upper triangle; 4 matrix-vector products)."""
        m = self.m
        if self.dense:
            z = self.inverse
            zx = z * ax[:, None, :]  # Z[j, k, l] a_x[j, l]
            zy = z * ay[:, None, :]
            sxx = np.einsum("jk,jkl->kl", ax, zx)
            sxy = np.einsum("jk,jkl->kl", ax, zy)
            syy = np.einsum("jk,jkl->kl", ay, zy)
            return np.block([[sxx, sxy], [sxy.T, syy]])
        l1, l2, dd = self.l1, self.l2, self.dd
        sxx = np.zeros((m, m))
        sxy = np.zeros((m, m))
        syx = np.zeros((m, m))
        syy = np.zeros((m, m))
        below: np.ndarray | None = None  # rows k+1 and k+2 of every W_j^-1, from their diagonals on
        below2: np.ndarray | None = None
        for k in range(m - 1, -1, -1):
            row = np.empty((self.links, m - k))
            rest = row[:, 1:]
            rest[:] = 0.0
            if below is not None:
                rest -= l1[:, k + 1, None] * below
            if below2 is not None and below is not None:
                rest[:, :1] -= l2[:, k + 2, None] * below[:, 1:2]  # Z[k+2, k+1] = Z[k+1, k+2]
                rest[:, 1:] -= l2[:, k + 2, None] * below2
            diag = 1.0 / dd[:, k]
            if k + 1 < m:
                diag = diag - l1[:, k + 1] * rest[:, 0]
            if k + 2 < m:
                diag = diag - l2[:, k + 2] * rest[:, 1]
            row[:, 0] = diag
            px = row * ax[:, k:]
            py = row * ay[:, k:]
            sxx[k, k:] = ax[:, k] @ px
            sxy[k, k:] = ax[:, k] @ py
            syx[k, k:] = ay[:, k] @ px
            syy[k, k:] = ay[:, k] @ py
            below2, below = below, row
        # the lower triangles by symmetry of each W_j^-1: S_ab[l, k] = S_ba[k, l]
        lower = np.tril_indices(m, -1)
        sxx[lower] = sxx.T[lower]
        syy[lower] = syy.T[lower]
        sxy[lower] = syx.T[lower]
        return np.block([[sxx, sxy], [sxy.T, syy]])


def _banded(blocks: list[np.ndarray], m: int, r: int) -> np.ndarray:
    """The upper triangle of the block-pentadiagonal `(m r, m r)` matrix whose block `(k, k + e)`
    is `blocks[e][k]` (`(m - e, r, r)`, e = 0, 1, 2) in LAPACK's upper band storage
    `(3 r, m r)` (half-bandwidth `3 r - 1`: entry (i, j) at row `3 r - 1 + i - j`, column j),
    written column by column of the blocks: no index arrays beyond `(r, m)`."""
    width = 3 * r - 1
    band = np.zeros((width + 1, m * r))
    knots = np.arange(m)
    for e, block in enumerate(blocks):
        cols = (knots[: m - e] + e) * r
        for b in range(r):
            a = np.arange(r if e else b + 1)  # the diagonal blocks: their upper triangle only
            band[(width + a - b - e * r)[:, None], (cols + b)[None, :]] = block[:, a, b].T
    return band


def set_step_bytes(max_bytes: int) -> None:
    """Let a Newton step hold at most `max_bytes` (>= 1 MiB; NBAR_REFINE_STEP_BYTES sets the
    default at import)."""
    global MAX_STEP_BYTES
    if int(max_bytes) < 1 << 20:
        raise ValueError(f"a Newton step's bytes must be at least 1 MiB (1048576), got {max_bytes!r}")
    MAX_STEP_BYTES = int(max_bytes)


def step_bytes(links: int, m: int, reduced: bool) -> int:
    """Bytes a Newton step holds at most for `links` non-base angles over `m` interior knots:
    `Q` (8 m^2), about twenty `(m, n')` iterates, gradients and Jacobians (160 per link x knot)
    and, by the Schur complement, its four `(m, m)` blocks, `S` and a copy (96 m^2; with batched
    dense inverses also 16 links m^2), or by the null space (`_Reduced`), per knot the bases
    `(n', n')` and QR workspace, the reduced blocks and the band and its factor (8 (2 n'^2 +
    11 r^2), r = n' - 2): about 100 n' bytes per link x knot, the cells times the band width.
    Measured peaks (tracemalloc, 12 x 2000 to 1000 x 200) are 0.8-1.2 times this."""
    q = 8 * m * m + 160 * m * links
    if reduced:
        r = max(links - 2, 1)
        return q + 8 * m * (2 * links * links + 11 * r * r)
    dense = links * m**3 <= DENSE_FLOPS
    return q + 96 * m * m + (16 * links * m * m if dense else 0)


def use_reduced(links: int, m: int) -> bool:
    """Whether the null-space system (`_Reduced`) is the cheaper step for `links` non-base angles
    over `m` interior knots: its banded Cholesky costs about `9 m r^3` (`r = links - 2`), the
    Schur path `links m^2 + m^3` (bench: crossover near r = 4 at 18 knots, r = 12 at 98), and
    it is taken only when it fits `MAX_STEP_BYTES` where the Schur path does not."""
    r = links - 2
    if r < 1:
        return False
    cheaper = 9 * r**3 <= links * m + m * m
    fits, schur_fits = (step_bytes(links, m, True) <= MAX_STEP_BYTES, step_bytes(links, m, False) <= MAX_STEP_BYTES)
    return (cheaper and fits) or (fits and not schur_fits)


def _null_bases_reference(ax: np.ndarray, ay: np.ndarray, closure: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`_null_bases` by numpy's complete QR (LAPACK's dgeqrf and dorgqr)."""
    basis, tri = np.linalg.qr(np.stack([ax, ay], axis=2), mode="complete")  # (m, n', n'), (m, n', 2)
    r11, r12, r22 = tri[:, 0, 0], tri[:, 0, 1], tri[:, 1, 1]
    # A_k = R1^T Y^T, so dX = Y R1^-T (-c) (forward substitution with the 2 x 2 R1^T)
    with np.errstate(divide="ignore", invalid="ignore"):  # a singular knot: refused by the caller
        y1 = -closure[0] / r11
        y2 = (-closure[1] - r12 * y1) / r22
    rng = basis[:, :, 0] * y1[:, None] + basis[:, :, 1] * y2[:, None]
    return basis[:, :, 2:], rng, np.stack([r11, r12, r22], axis=1)


def _null_bases(ax: np.ndarray, ay: np.ndarray, closure: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each knot's null-space basis `Z (m, n', n'-2)` of its closure rows `ax, ay` `(m, n')`, the
    minimum-norm solution `(m, n')` of `A_k dX_k = -c_k` (`closure (2, m)`) and the triangle
    `(r11, r12, r22)` `(m, 3)` of the QR of `A_k^T`. In the compiled core (`null_bases`; the
    reference by numpy's QR without it)."""
    core = kernels()
    if core is None:
        return _null_bases_reference(ax, ay, closure)
    m, links = ax.shape
    z, rng, tri = np.empty((m, links, links - 2)), np.empty((m, links)), np.empty((m, 3))
    core.null_bases(np.ascontiguousarray(ax, dtype=float), np.ascontiguousarray(ay, dtype=float),
                    np.ascontiguousarray(closure, dtype=float), z, rng, tri)
    return z, rng, tri


class _Reduced:
    """The Newton step by the null space of each knot's closure rows, for knot-major `(m, n')`
    closure Jacobian `ax, ay`: `Z_k` and the minimum-norm solution of `A_k dX_k = -c_k` are
    computed once per iterate, the banded reduced Hessian per shift (in the compiled core:
    `reduced_step`; `step_reference` by LAPACK's banded Cholesky). Raises `_Singular` at a
    (nearly) singular configuration (rank of `A_k` below 2)."""

    def __init__(self, q: np.ndarray, ax: np.ndarray, ay: np.ndarray, closure: np.ndarray) -> None:
        m, links = ax.shape
        self.q, self.m, self.r = q, m, links - 2
        self.z, self.range, tri = _null_bases(ax, ay, closure)  # (m, n', r), (m, n'), (m, 3)
        scale = float(np.abs(tri).max())
        if not (np.all(np.isfinite(tri)) and min(np.abs(tri[:, 0]).min(), np.abs(tri[:, 2]).min()) > 1e-10 * scale):
            raise _Singular("a knot is at a singular configuration")
        self.bands = tuple(np.ascontiguousarray(np.diag(q, e)) for e in range(3))  # Q's diagonals (m,), (m-1,), (m-2,)

    def step(self, h: np.ndarray, g: np.ndarray, shift: float) -> np.ndarray | None:
        """`dX (m, n')` for curvature `h` and gradient `g` (knot-major `(m, n')`) at this shift,
        or None when the reduced Hessian is not positive definite (the inertia is wrong)."""
        core = kernels()
        if core is None:
            return self.step_reference(h, g, shift)
        out = np.empty_like(self.range)
        ok = core.reduced_step(self.z, self.range, np.ascontiguousarray(h, dtype=float), np.ascontiguousarray(g, dtype=float),
                               *self.bands, float(shift), out)
        return out if ok else None

    @functools.cached_property
    def _cross(self) -> list[np.ndarray]:
        """`Z_k^T Z_{k+e}` `(m - e, r, r)` for e = 1, 2 (the reference's off-diagonal blocks, once per iterate)."""
        return [np.einsum("kia,kib->kab", self.z[:-e], self.z[e:]) for e in (1, 2) if e < self.m]

    def step_reference(self, h: np.ndarray, g: np.ndarray, shift: float) -> np.ndarray | None:
        """`step` by numpy and LAPACK's banded Cholesky."""
        m, r, q, z = self.m, self.r, self.q, self.z
        curv = h + shift
        hd = q @ self.range + curv * self.range
        rhs = -np.einsum("kir,ki->kr", z, g + hd).ravel()
        diag = np.einsum("kia,ki,kib->kab", z, curv, z)
        diag[:, np.arange(r), np.arange(r)] += self.bands[0][:, None]
        blocks = [diag] + [self.bands[e][:, None, None] * self._cross[e - 1] for e in (1, 2) if e < m]
        band = _banded(blocks, m, r)
        try:
            factor = scipy.linalg.cholesky_banded(band, check_finite=False)
        except scipy.linalg.LinAlgError:
            return None
        zz = scipy.linalg.cho_solve_banded((factor, False), rhs, check_finite=False).reshape(m, r)
        out = self.range + np.einsum("kir,kr->ki", z, zz)
        return out if np.all(np.isfinite(out)) else None


def _least_squares_multipliers(g: np.ndarray, ax: np.ndarray, ay: np.ndarray) -> np.ndarray:
    """`lam (m, 2)` minimising `|g + A^T lam|` knot by knot (A A^T is 2 x 2 per knot); all `(m, n')`."""
    axx = np.einsum("kj,kj->k", ax, ax)
    axy = np.einsum("kj,kj->k", ax, ay)
    ayy = np.einsum("kj,kj->k", ay, ay)
    bx = -np.einsum("kj,kj->k", ax, g)
    by = -np.einsum("kj,kj->k", ay, g)
    det = axx * ayy - axy * axy
    det = np.where(np.abs(det) > 1e-300, det, 1e-300)
    return np.stack([(ayy * bx - axy * by) / det, (axx * by - axy * bx) / det], axis=1)


def _solve_with_inertia(schur: np.ndarray, rhs: np.ndarray, negative: int) -> np.ndarray | None:
    """`S^-1 rhs` if `S` has exactly `negative` negative eigenvalues (and is well conditioned),
    else None. With positive definite blocks (the common case) a Cholesky factorisation both
    checks the inertia and solves; otherwise the eigenvalues are counted."""
    if negative == 0:
        try:
            factor = scipy.linalg.cho_factor(schur, check_finite=False)
        except scipy.linalg.LinAlgError:
            return None
        if not np.all(np.isfinite(factor[0])):
            return None
        return scipy.linalg.cho_solve(factor, rhs, check_finite=False)
    eig = np.linalg.eigvalsh(schur)
    if not (np.all(np.isfinite(eig)) and np.abs(eig).min() > 1e-14 * np.abs(eig).max() and int((eig < 0).sum()) == negative):
        return None
    return np.linalg.solve(schur, rhs)


def _schur_step(q: np.ndarray, h: np.ndarray, ax: np.ndarray, ay: np.ndarray, g: np.ndarray, closure: np.ndarray,
                shift: float, last_shift: float) -> np.ndarray | None:
    """The step `dX (m, n')` through the Schur complement on the closure multipliers at this
    shift (link-major inputs as `_newton_step`'s), or None when the inertia is wrong."""
    m = q.shape[0]
    try:
        blocks = _Blocks(q, h, shift)
    except _Singular:
        return None
    if shift == 0.0 and blocks.negative and last_shift > 0.0:
        return None  # indefinite blocks right after a shifted step: rarely worth a Schur test
    u = blocks.solve(g)
    rhs = closure - np.concatenate([np.sum(ax * u, axis=0), np.sum(ay * u, axis=0)])
    plus = _solve_with_inertia(blocks.schur(ax, ay), rhs, blocks.negative)
    if plus is None:
        return None
    lx, ly = plus[:m], plus[m:]
    step = -(u + blocks.solve(ax * lx[None, :] + ay * ly[None, :])).T
    return step if np.all(np.isfinite(step)) else None


def _newton_step(q: np.ndarray, h: np.ndarray, ax: np.ndarray, ay: np.ndarray, g: np.ndarray, closure: np.ndarray,
                 last_shift: float, deadline: float) -> tuple[np.ndarray, float] | None:
    """The SQP step `dX (m, n')` and the shift it used, or None when no shift gives a usable
    system before `deadline`. Link-major inputs `(n', m)`: curvature `h`, closure Jacobian `ax, ay`, gradient
    `g`; `closure (2m,)`. Inertia correction as Ipopt does it: the KKT matrix must have exactly
    `2m` negative eigenvalues, i.e. `S` as many as the blocks together, or the shift grows."""
    m = q.shape[0]
    scale = float(np.abs(np.diag(q)).max())
    reduced = None
    if use_reduced(g.shape[0], m):
        try:
            reduced = _Reduced(q, ax.T, ay.T, closure.reshape(2, m))
        except _Singular:
            reduced = None  # the Schur path, which has its own checks
    shift = 0.0  # Ipopt's rule: no shift first, then a third of the last one, then growing
    for _ in range(40):
        if clock.now() > deadline:
            return None
        if reduced is not None:
            step = reduced.step(h.T, g.T, shift)
            if step is not None:
                return step, shift
        else:
            found = _schur_step(q, h, ax, ay, g, closure, shift, last_shift)
            if found is not None:
                return found, shift
        if shift > 0.0:
            shift *= 4.0
        elif last_shift > 0.0:
            shift = max(1e-8 * scale, last_shift / 3.0)
        else:  # a quarter of what makes every block at least Q (h's most negative entry)
            shift = max(1e-8 * scale, 0.25 * float(-h.min()))
    return None


def solve(lengths: np.ndarray, start: np.ndarray, goal: np.ndarray, init: np.ndarray, weight: float,
          knot_step: float, tol: float, max_iter: int, deadline: float) -> StructuredResult:
    """Newton-SQP from the interior knots `init (m, n)` (closed) between `start` and `goal` `(n,)`.

    Stops before an iteration that, costing what the last one did, would end past `deadline` (a
    `time.perf_counter()` value), with `Outcome.TIME_LIMIT`; does not start when a step would
    hold more than `MAX_STEP_BYTES` (`Outcome.TOO_LARGE`). The iterate returned is always closed
    and within the knot-step bound.
    """
    m = init.shape[0]
    links = lengths.size - 1
    if step_bytes(links, m, use_reduced(links, m)) > MAX_STEP_BYTES:
        return StructuredResult(np.array(init, dtype=float), Outcome.TOO_LARGE, 0, np.nan, np.inf, 0)
    ell = lengths[1:]
    q = _hessian(m + 2, float(weight))
    q_norm = float(np.abs(q).sum(axis=1).max())  # how far the gradient moves per unit of angle
    base = float(start[0])
    x = np.array(init, dtype=float, copy=True)

    def free_of(inner: np.ndarray) -> np.ndarray:
        return np.vstack([start[None, 1:], inner[:, 1:], goal[None, 1:]])

    def within_bound(free: np.ndarray) -> bool:
        return bool(largest_steps(free).max() <= knot_step)

    free = free_of(x)
    f = objective(free, weight)
    shifts, shift = 0, 0.0
    stationarity = np.inf
    last = time.perf_counter()
    for it in range(max_iter + 1):
        now = time.perf_counter()
        iteration, last = now - last, now  # the next one is taken to cost as much
        g = _gradient(free, weight)  # (m, n')
        c, s = np.cos(x[:, 1:]), np.sin(x[:, 1:])
        ax, ay = -ell * s, ell * c  # d closure / d theta, (m, n')
        lam = _least_squares_multipliers(g, ax, ay)
        reduced = g + ax * lam[:, :1] + ay * lam[:, 1:]
        g_scale = max(1.0, float(np.abs(g).max()))
        stationarity = float(np.abs(reduced).max() / g_scale)
        rounding = q_norm * np.finfo(float).eps * max(1.0, float(np.abs(free).max())) / g_scale
        if stationarity <= max(tol, rounding):
            return StructuredResult(x, Outcome.CONVERGED, it, f, stationarity, shifts)
        if it == max_iter:
            return StructuredResult(x, Outcome.MAX_ITER, it, f, stationarity, shifts)
        if clock.called_off() or now + (iteration if it else 0.0) > deadline:
            return StructuredResult(x, Outcome.TIME_LIMIT, it, f, stationarity, shifts)
        h = -ell * (lam[:, :1] * c + lam[:, 1:] * s)  # curvature of lam . c, (m, n')
        closure = np.stack([np.cos(x) @ lengths, np.sin(x) @ lengths])  # (2, m), ~0 on the manifold
        newton = _newton_step(q, h.T, ax.T, ay.T, g.T, closure.ravel(), shift, deadline)
        if newton is None:
            late = clock.now() > deadline
            return StructuredResult(x, Outcome.TIME_LIMIT if late else Outcome.STALLED, it, f, stationarity, shifts)
        step, shift = newton
        shifts += shift > 0
        slope = float(np.sum(g * step))
        alpha, accepted = 1.0, False
        for _ in range(MAX_HALVINGS):
            if clock.now() > deadline:
                return StructuredResult(x, Outcome.TIME_LIMIT, it, f, stationarity, shifts)
            trial = x.copy()
            trial[:, 1:] += alpha * step
            trial = planner.project_closure(lengths, trial)
            trial[:, 0] = base
            trial_free = free_of(trial)
            if np.all(np.isfinite(trial)) and within_bound(trial_free):
                f_trial = objective(trial_free, weight)
                if f_trial <= f + ARMIJO * alpha * min(slope, 0.0) + 1e-15 * abs(f):
                    accepted = True
                    break
            alpha *= 0.5
        if not accepted:
            return StructuredResult(x, Outcome.STALLED, it, f, stationarity, shifts)
        x, free, f = trial, trial_free, f_trial
    return StructuredResult(x, Outcome.MAX_ITER, max_iter, f, stationarity, shifts)  # pragma: no cover
