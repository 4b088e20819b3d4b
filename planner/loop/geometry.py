"""Elementary geometry of closed chains: stable triangle angles, wrapping, closure residual and
projection of a nearly closed configuration onto exact closure (the last two over rows of
angles in the compiled core, whose numpy twins are `closure_residual_reference` and
`projected_onto_closure_reference`)."""

from __future__ import annotations

from typing import cast

import numpy as np

from planner._blocks import BLOCK, PARALLEL_FROM, for_blocks
from planner.core import kernels

TWO_PI = 2.0 * np.pi


def wrap(angle: object) -> np.ndarray:
    """Wrap angles to [-pi, pi] (nearest multiple of 2 pi removed; cheaper than a modulo)."""
    angle = np.asarray(angle, dtype=float)
    return angle - TWO_PI * np.rint(angle / TWO_PI)


def joint_angles(path: object) -> np.ndarray:
    """Joint angles of link angles `(K, n)` (or `(n,)`), same shape: joint i between link i-1
    and link i is `theta_i - theta_{i-1}` (joint 0 between link n-1 and the base), continuous
    along a path because the link angles are."""
    arr = np.asarray(path, dtype=float)
    return arr - np.roll(arr, 1, axis=-1)


def triangle_rotation(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cosine and sine (>= 0) of the angle opposite side `c` of the triangle with sides `a`,
    `b`, `c` (arrays, broadcast), without trigonometric functions.

    From the half-angle form `tan^2(C/2) = num / den` with `num = (c-a+b)(c+a-b)` and
    `den = (a+b-c)(a+b+c)`: `cos C = (den - num) / (den + num)` and
    `sin C = 2 sqrt(num den) / (den + num)`. Near degenerate triangles both keep the precision
    of their inputs (the law of cosines loses half the digits). Side triples that violate the
    triangle inequality by rounding are clamped to the degenerate angle (0 or pi).
    """
    num = (c - a) + b  # every temporary has the full broadcast shape: the rest is in place
    other = (c + a) - b
    num *= other
    np.maximum(num, 0.0, out=num)
    ab = a + b
    np.subtract(ab, c, out=other)
    den = ab + c
    den *= other
    np.maximum(den, 0.0, out=den)
    total = num + den
    cos = den - num
    cos /= total
    sin = np.multiply(num, den, out=num)
    np.sqrt(sin, out=sin)
    sin *= 2.0
    sin /= total
    return cos, sin


def closure_residual(lengths: object, theta: object) -> np.ndarray:
    """Relative closure residual `|sum_i l_i u_i| / sum_i l_i` (no input checks).

    `lengths` is `(n,)`, `theta` is `(n,)` or `(K, n)` (arrays or lists); returns a scalar
    array or `(K,)`. Rows are done in blocks (`row_blocks`).
    """
    lengths = np.ascontiguousarray(lengths, dtype=float)
    theta = np.asarray(theta, dtype=float)
    core = kernels()
    if core is not None and theta.ndim == 1 and lengths.shape == theta.shape:  # one configuration
        # a numpy float, as the reference gives for one configuration
        return cast(np.ndarray, np.float64(core.closure_relative(np.ascontiguousarray(theta), lengths, np.add.reduce(lengths))))
    if core is None or theta.ndim != 2 or lengths.shape != theta.shape[1:]:
        return closure_residual_reference(lengths, theta)
    x, y = np.empty(theta.shape[0]), np.empty(theta.shape[0])
    for_blocks(theta.shape[0], theta.shape[1], lambda lo, hi: core.closure_sums(theta[lo:hi], lengths, x[lo:hi], y[lo:hi]))
    return np.hypot(x, y) / lengths.sum()


def closure_residual_reference(lengths: object, theta: object) -> np.ndarray:
    """`closure_residual` in numpy (the compiled core's twin): NaN, without a warning, where an
    angle is not finite."""
    lengths = np.asarray(lengths, dtype=float)
    theta = np.asarray(theta, dtype=float)
    if theta.ndim < 2 or theta.size <= BLOCK:
        with np.errstate(invalid="ignore"):
            return np.hypot(np.cos(theta) @ lengths, np.sin(theta) @ lengths) / lengths.sum()
    x = np.empty(theta.shape[0])
    y = np.empty(theta.shape[0])

    def block(lo: int, hi: int) -> None:  # einsum, not matmul: BLAS's own threads would serialise the blocks
        buf = np.cos(theta[lo:hi])
        np.einsum("kn,n->k", buf, lengths, out=x[lo:hi])
        np.sin(theta[lo:hi], out=buf)
        np.einsum("kn,n->k", buf, lengths, out=y[lo:hi])

    for_blocks(theta.shape[0], theta.shape[1], block)
    return np.hypot(x, y) / lengths.sum()


#: Rows at most this wide get their maximum column by column (see `row_max`).
NARROW = 24


def row_max(rows: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Each row's largest entry: `rows (K, n)` -> `out (K,)`. NumPy reduces a narrow row in
    an inner loop of n entries (measured 5000 x 6: 217 us); up to `NARROW` columns one
    `maximum` per column runs along K instead (14 us)."""
    if rows.shape[1] > NARROW or rows.shape[1] < 2:
        return rows.max(axis=1, out=out)
    np.maximum(rows[:, 0], rows[:, 1], out=out)
    for j in range(2, rows.shape[1]):
        np.maximum(out, rows[:, j], out=out)
    return out


def largest_steps(path: np.ndarray) -> np.ndarray:
    """Largest change of any angle between consecutive rows of `path (K, n)` (not wrapped): `(K-1,)`;
    in the compiled core for a C-contiguous path too small for the row blocks' threads."""
    out = np.empty(path.shape[0] - 1)
    core = kernels()
    if core is not None and path.size < PARALLEL_FROM and path.flags.c_contiguous and path.dtype == np.float64:
        core.largest_steps(path, out)
        return out

    def block(lo: int, hi: int) -> None:
        d = path[lo + 1 : hi + 1] - path[lo:hi]
        np.abs(d, out=d)
        row_max(d, out[lo:hi])

    for_blocks(path.shape[0] - 1, path.shape[1], block)
    return out


def project_closure(lengths: object, theta: object, iterations: int = 4, tol: float = 1e-15) -> np.ndarray:
    """Move the non-base angles of `theta` onto exact closure by minimum-norm Newton steps.

    Vectorised over samples: `theta` is `(n,)` or `(K, n)`, the result has the same shape.
    Link 0 (the base) is never moved. Used only to clean up inputs and interpolated samples
    that are already close to closure; it is not how the planner's moves comply. Rows are done
    in blocks (`row_blocks`), each until its rows close to `tol` or for `iterations` steps.
    """
    return projected_onto_closure(lengths, theta, iterations, tol)[0]


def projected_onto_closure(lengths: object, theta: object, iterations: int = 4,
                           tol: float = 1e-15) -> tuple[np.ndarray, np.ndarray]:
    """`project_closure`, and whether each row was seen to close to `tol` relative `(K,)`
    (bool, or a scalar for `(n,)`): the rows not seen to need their residual measured. In the
    compiled core, row by row (`projected_onto_closure_reference` without it)."""
    lengths = np.ascontiguousarray(lengths, dtype=float)
    theta = np.array(theta, dtype=float, order="C", copy=True)
    core = kernels()
    if core is None or theta.ndim not in (1, 2) or lengths.shape != theta.shape[-1:]:
        return projected_onto_closure_reference(lengths, theta, iterations, tol)
    th = theta.reshape(-1, theta.shape[-1])
    closed = np.zeros(th.shape[0], dtype=np.uint8)
    limit = tol * float(lengths.sum())
    for_blocks(th.shape[0], th.shape[1],
               lambda lo, hi: core.project_rows(th[lo:hi], lengths, iterations, limit, closed[lo:hi]))
    done = closed.astype(bool)
    return (th[0], done[0]) if theta.ndim == 1 else (th, done)


def projected_onto_closure_reference(lengths: object, theta: object, iterations: int = 4,
                                     tol: float = 1e-15) -> tuple[np.ndarray, np.ndarray]:
    """`projected_onto_closure` in numpy (the compiled core's twin): each block of rows stepped
    together until all of them close."""
    lengths = np.asarray(lengths, dtype=float)
    theta = np.array(theta, dtype=float, copy=True)
    single = theta.ndim == 1
    th = theta[None, :] if single else theta
    total = lengths.sum()
    w = lengths.copy()
    w[0] = 0.0  # the base does not move
    closed = np.zeros(th.shape[0], dtype=bool)
    width = 4 * th.shape[1]
    if th.shape[0] * width <= BLOCK:  # one block: matmul
        def dot(a: np.ndarray) -> np.ndarray:
            return a @ lengths
    else:  # einsum, not matmul: BLAS's own threads would serialise the blocks
        def dot(a: np.ndarray) -> np.ndarray:
            return np.einsum("kn,n->k", a, lengths)

    def block(lo: int, hi: int) -> None:
        rows = th[lo:hi]
        for _ in range(iterations):
            c, s = np.cos(rows), np.sin(rows)
            rx, ry = dot(c), dot(s)
            if np.all(np.hypot(rx, ry) <= tol * total):
                closed[lo:hi] = True
                break
            # J = [[-l s], [l c]] with the base column removed; J J^T is 2x2 per sample.
            jx, jy = s, c
            jx *= -w
            jy *= w
            a11 = np.einsum("kn,kn->k", jx, jx)
            a12 = np.einsum("kn,kn->k", jx, jy)
            a22 = np.einsum("kn,kn->k", jy, jy)
            det = a11 * a22 - a12 * a12
            det = np.where(np.abs(det) > 1e-300, det, np.inf)
            # solve (J J^T) lam = -r
            lx = (-rx * a22 + ry * a12) / det
            ly = (-ry * a11 + rx * a12) / det
            jx *= lx[:, None]
            jy *= ly[:, None]
            rows += jx
            rows += jy

    for_blocks(th.shape[0], width, block)
    return (th[0], closed[0]) if single else (th, closed)
