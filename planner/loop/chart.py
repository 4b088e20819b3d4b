"""Reachable-distance coordinates of a closed chain (planner-math.md, section 3).

A chart fixes an order of m rigid units (single links, or links fused by accordion-moves) with
lengths `L (m,)`. Partial sums `s_k` of the unit vectors give diagonals `d (m-1,)` with
`d[0] = L[0]` and `d[m-2] = L[m-1]`; triangle `j` (1..m-2) has sides `d[j-1], L[j], d[j]` and
orientation `sigma[j-1]` in {+1, -1} (0 where it is degenerate, so either sign is the same
configuration). A configuration modulo rotation is a pair (d in D, sigma); D is a convex
polytope, so straight lines in D with the signs held are exact closed motions.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from itertools import accumulate
from typing import Protocol

import numpy as np

from planner._blocks import for_blocks
from planner.core import kernels
from planner.errors import ConstructionError

from .geometry import triangle_rotation

#: A triangle whose angle at the origin is within this of 0 or pi counts as degenerate.
DEGENERATE_ANGLE = 1e-9
#: Relative slack of interval tests (lengths normalised by their sum).
INTERVAL_TOL = 1e-12
#: A chart is used only where every diagonal at its ends exceeds this fraction of the total.
MIN_DIAGONAL = 1e-6
#: `build_point` accepts an anchor or an empty interval within this many interval tolerances
#: (rounding), and refuses beyond.
ANCHOR_SLACK = 1e3

class Pick(Protocol):
    """Chooses diagonal `d[i]` in its feasible interval `[lo, hi]` (`build_point` calls it once
    per free index, in order).

    `[tri_lo, tri_hi]` is the interval of triangle i (its ends make that triangle degenerate);
    `[fut_lo, fut_hi]` the distances from which the links up to index `anchor` can still reach
    the anchor's value (its ends, where positive, make every triangle up to the anchor
    degenerate). Plain positional floats, not an object: this runs O(m) times per point.
    """

    def __call__(self, i: int, lo: float, hi: float, tri_lo: float, tri_hi: float,
                 fut_lo: float, fut_hi: float, anchor: int) -> float: ...


def nearest_pick(target: np.ndarray) -> Pick:
    """pick(): every free diagonal as close as possible to `target (m-1,)` (the rest comply)."""
    target_l = target.tolist()

    def pick(i: int, lo: float, hi: float, tri_lo: float, tri_hi: float,
             fut_lo: float, fut_hi: float, anchor: int) -> float:
        return min(max(target_l[i], lo), hi)

    return pick


@dataclass(frozen=True)
class Coordinates:
    """Reachable-distance coordinates of two configurations in one chart: diagonals `(m-1,)`
    and triangle signs `(m-2,)` of `x` (where the move starts) and of `g` (its goal)."""

    d_x: np.ndarray
    s_x: np.ndarray
    d_g: np.ndarray
    s_g: np.ndarray


@dataclass(frozen=True)
class Chart:
    """One order of units of a linkage.

    link_lengths: `(n,)` lengths of the links.
    unit_lengths: `(m,)` lengths of the units, in chart order.
    unit_of_link: `(n,)` chart position of the unit that holds each link.
    offsets: `(n,)` angle of each link minus the direction of its unit (0 for single links).
    base_angle: the fixed angle of link 0.
    """

    link_lengths: np.ndarray
    unit_lengths: np.ndarray
    unit_of_link: np.ndarray
    offsets: np.ndarray
    base_angle: float

    @classmethod
    def of_links(cls, lengths: np.ndarray, order: Sequence[int] | np.ndarray, base_angle: float) -> Chart:
        """Chart of single links in the given order (a permutation of `range(n)`)."""
        perm = np.asarray(order, dtype=int)
        position = np.empty_like(perm)
        position[perm] = np.arange(perm.size)
        return cls(lengths, lengths[perm], position, np.zeros(lengths.size), base_angle)

    @cached_property
    def identity(self) -> bool:
        """Whether the units are the single links in loop order (no reordering needed)."""
        return self.unit_of_link.size == self.m and bool((self.unit_of_link == np.arange(self.m)).all())

    @property
    def m(self) -> int:
        return self.unit_lengths.size

    @cached_property
    def total(self) -> float:
        return float(self.unit_lengths.sum())

    def unit_vectors(self, theta: np.ndarray) -> np.ndarray:
        """Vectors `(m, 2)` of the units of configuration `theta (n,)`, in chart order."""
        w = self.link_lengths
        vx = np.bincount(self.unit_of_link, weights=w * np.cos(theta), minlength=self.m)
        vy = np.bincount(self.unit_of_link, weights=w * np.sin(theta), minlength=self.m)
        return np.stack([vx, vy], axis=1)

    @cached_property
    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`unit_lengths`, `unit_of_link` and `offsets` as the compiled core reads them (contiguous
        floats, intp and floats)."""
        return (np.ascontiguousarray(self.unit_lengths, dtype=float), np.ascontiguousarray(self.unit_of_link, dtype=np.intp),
                np.ascontiguousarray(self.offsets, dtype=float))

    @cached_property
    def kernel_links(self) -> np.ndarray | None:
        """`links_in_order` as the compiled core reads it (contiguous intp), or None."""
        links = self.links_in_order
        return None if links is None else np.ascontiguousarray(links, dtype=np.intp)

    @cached_property
    def links_in_order(self) -> np.ndarray | None:
        """The link at each chart position `(m,)` when every unit is a single link, else None."""
        return np.argsort(self.unit_of_link) if self.m == self.link_lengths.size else None

    def coordinates(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Diagonals `d (m-1,)` and triangle signs `sigma (m-2,)` of a closed configuration
        `theta (n,)`; or of each row of a stack `theta (k, n)`: `(k, m-1)`, `(k, m-2)`."""
        rows = np.atleast_2d(theta)
        links = self.links_in_order
        core = kernels()
        if core is not None and links is not None:  # single links: the compiled core (the arithmetic below is its twin)
            d = np.empty((rows.shape[0], self.m - 1))
            sigma = np.empty((rows.shape[0], self.m - 2), dtype=np.int8)
            core.chart_coordinates(np.asarray(rows, dtype=float), self.kernel_arrays[0], self.kernel_links, DEGENERATE_ANGLE,
                                   d, sigma)
            return (d, sigma) if np.ndim(theta) == 2 else (d[0], sigma[0])
        if links is None:  # fused units: each unit's vector sums its links'
            vectors = np.stack([self.unit_vectors(row) for row in rows])
            vx, vy = vectors[..., 0], vectors[..., 1]
        else:
            ordered = rows[:, links]
            vx = self.unit_lengths * np.cos(ordered)
            vy = self.unit_lengths * np.sin(ordered)
        sx = np.add.accumulate(vx, axis=1)[:, :-1]
        sy = np.add.accumulate(vy, axis=1)[:, :-1]
        d = np.hypot(sx, sy)
        d[:, 0] = self.unit_lengths[0]
        d[:, -1] = self.unit_lengths[-1]
        cross = sx[:, :-1] * sy[:, 1:] - sy[:, :-1] * sx[:, 1:]
        dot = sx[:, :-1] * sx[:, 1:] + sy[:, :-1] * sy[:, 1:]
        alpha = np.arctan2(np.abs(cross), dot)
        sigma = np.where(cross >= 0, np.int8(1), np.int8(-1))
        sigma[(alpha < DEGENERATE_ANGLE) | (alpha > np.pi - DEGENERATE_ANGLE)] = 0
        return (d, sigma) if np.ndim(theta) == 2 else (d[0], sigma[0])

    def angles(self, d: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        """Link angles `(K, n)` of the configurations `(d[k], sigma[k])`: `d (K, m-1)`, `sigma`
        `(m-2,)` for every row or `(K, m-2)` per row.

        Exact to rounding: closure holds by construction (the unit vectors are differences of
        consecutive partial sums), no solver is involved. The diagonals' directions are a
        running product of each triangle's rotation (`triangle_rotation`, no trigonometric
        function), so the only transcendental function per angle is one `arctan2`. Link 0 gets
        `base_angle`; the others lie within 2 pi of it (`assemble` unwraps). Rows are done in
        blocks (`row_blocks`), so the temporaries stay in cache.
        """
        per_row = sigma.ndim == 2

        def rows(lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
            s = sigma[lo:hi].T if per_row else sigma[:, None]
            return (np.ascontiguousarray(d[lo:hi].T), s) if self.units_outer(hi - lo) else (d[lo:hi].T, s)

        return self._blocks(d.shape[0], rows)

    def line_angles(self, d_from: np.ndarray, delta: np.ndarray, sigma: np.ndarray, which: np.ndarray,
                    t: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """`angles` at the points `d_from[which[k]] + t[k] delta[which[k]]` of straight lines in
        D with signs `sigma[which[k]]`: `d_from`, `delta` `(S, m-1)`, `sigma (S, m-2)`, `which`
        and `t` `(K,)`; the points are made block by block, never all at once. Into `out`
        `(K, n)` when given."""
        if d_from.shape[0] == 1:
            start, step, signs = d_from[0][:, None], delta[0][:, None], sigma[0][:, None]

            def rows(lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
                tt = t[lo:hi]
                return (start + step * tt if self.units_outer(hi - lo) else (d_from[0] + tt[:, None] * delta[0]).T), signs

            return self._blocks(t.size, rows, out)
        start_t, step_t, signs_t = d_from.T.copy(), delta.T.copy(), sigma.T.copy()

        def rows_of(lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
            w = which[lo:hi]
            if self.units_outer(hi - lo):
                return np.take(start_t, w, axis=1) + np.take(step_t, w, axis=1) * t[lo:hi], np.take(signs_t, w, axis=1)
            return (d_from[w] + t[lo:hi, None] * delta[w]).T, sigma[w].T

        return self._blocks(t.size, rows_of, out)

    def units_outer(self, rows: int) -> bool:
        """Whether a block of `rows` rows is evaluated with the units on the outer axis (C order
        `(m-1, rows)`): when it has at least as many rows as units. The block's makers and
        `_angles_into` both follow this (a block of one row is both C and F contiguous, so its
        flags cannot tell)."""
        return rows >= self.m

    def _blocks(self, count: int, rows: Callable[[int, int], tuple[np.ndarray, np.ndarray]],
                out: np.ndarray | None = None) -> np.ndarray:
        theta = np.empty((count, self.link_lengths.size)) if out is None else out
        for_blocks(count, self.m, lambda lo, hi: self._angles_into(*rows(lo, hi), theta[lo:hi]))
        return theta

    def _angles_into(self, d: np.ndarray, sigma: np.ndarray, out: np.ndarray) -> None:
        """Link angles into `out (K, n)` from diagonals `d (m-1, K)` and signs `(m-2, K)` or
        `(m-2, 1)`, units on the first axis. Either memory order works at full speed: a block of
        many short rows comes with the units outer (C order, see `units_outer`), a few long rows
        as a transposed view; every temporary follows `d`'s order, so NumPy's inner loops run along the long
        axis (on `(K, m-1)` rows of six links they ran 4 entries at a time, 1.6x slower)."""
        core = kernels()
        if core is not None:  # the compiled core, row by row (this method's arithmetic below is its twin)
            signs = np.broadcast_to(np.asarray(sigma, dtype=np.int8).T, (d.shape[1], self.m - 2))
            core.chart_angles(d.T, signs, *self.kernel_arrays, float(self.base_angle), out)
            return
        L = self.unit_lengths
        m, count = self.m, d.shape[1]
        cos, sin = triangle_rotation(d[:-1], d[1:], L[1:-1, None])
        units_outer = self.units_outer(count)

        def like_d(rows: int) -> np.ndarray:
            return np.empty((rows, count), complex) if units_outer else np.empty((count, rows), complex).T

        turn = like_d(m - 1)
        turn[0] = 1.0
        turn.real[1:] = cos
        np.multiply(sin, sigma, out=turn.imag[1:])
        if units_outer:  # row by row: NumPy's complex cumprod is not vectorised (measured 2-4x slower)
            for j in range(2, m - 1):
                turn[j] *= turn[j - 1]
        else:
            np.cumprod(turn, axis=0, out=turn)
        turn *= d  # the partial sums s_1 .. s_{m-1}
        v = like_d(m)
        v[0] = turn[0]
        np.subtract(turn[1:], turn[:-1], out=v[1:-1])
        np.negative(turn[-1], out=v[-1])
        phi = np.arctan2(v.imag, v.real)
        theta = out.T
        np.add(phi if self.identity else phi[self.unit_of_link], self.offsets[:, None], out=theta)
        theta += self.base_angle - theta[0]

    def usable_coordinates(self, x: np.ndarray, g: np.ndarray) -> Coordinates | None:
        """Coordinates of configurations `x` and `g` `(n,)`, or None where a diagonal at either
        nearly vanishes (there the split into triangles loses an angle: use another order)."""
        d, s = self.coordinates(np.array([x, g]))  # np.array of two rows: a third of np.stack's cost
        if d.min() < MIN_DIAGONAL * self.total:
            return None
        d_x, d_g = d
        s_x, s_g = s
        return Coordinates(d_x, s_x, d_g, s_g)

    def degenerate(self, d: np.ndarray) -> np.ndarray:
        """Boolean `(m-2,)`: which triangles are degenerate at diagonals `d (m-1,)`."""
        L = self.unit_lengths[1:-1]
        tol = INTERVAL_TOL * self.total * 10
        a, b = d[:-1], d[1:]
        return (np.abs(b - (a + L)) <= tol) | (np.abs(b - np.abs(a - L)) <= tol)


def reach(lengths: np.ndarray) -> tuple[float, float]:
    """End-to-end distances `[lo, hi]` an open chain with these lengths can realise."""
    total = float(lengths.sum())
    return max(0.0, 2.0 * float(lengths.max()) - total), total


def build_point(
    L: np.ndarray, pick: Pick, anchors: Mapping[int, float] | None = None, floor: float = 0.0
) -> np.ndarray:
    """A point `d (m-1,)` of D chosen index by index (O(m)), with `d[i] = anchors[i]` fixed.

    At index i the feasible interval is the triangle interval of triangle i intersected with
    the distances from which the links up to the next anchor (or the chain's end) can still
    reach that anchor's value; `pick` chooses inside it, so the remaining problem stays
    feasible. Values below `floor` are avoided where the interval allows.
    """
    m = L.size
    Ls = L.tolist()
    d = [0.0] * (m - 1)
    d[0] = Ls[0]
    d[m - 2] = Ls[m - 1]
    if m < 4:
        return np.asarray(d)
    fixed = dict(anchors or {})
    fixed[m - 1] = 0.0  # the chain closes: |s_m| = 0
    prefix = [0.0, *accumulate(Ls)]  # the same sums as np.cumsum (both add in order)
    # seg_max[p] = max L[p..a] for the anchor a that closes the segment holding p
    seg_max = np.empty(m)
    nxt = np.empty(m, dtype=int)
    start = 1
    for a in sorted(fixed):
        if a < 1:
            continue
        seg = L[start : a + 1]
        seg_max[start : a + 1] = np.maximum.accumulate(seg[::-1])[::-1]
        nxt[start : a + 1] = a
        start = a + 1
    seg_max_l = seg_max.tolist()
    nxt_l = nxt.tolist()
    tol = INTERVAL_TOL * prefix[-1]
    for i in range(1, m - 2):
        prev = d[i - 1]
        tri_lo = abs(prev - Ls[i])
        tri_hi = prev + Ls[i]
        if i in fixed:
            value = fixed[i]
            if not tri_lo - ANCHOR_SLACK * tol <= value <= tri_hi + ANCHOR_SLACK * tol:
                raise anchor_outside(i, value)
            d[i] = value
            continue
        a = nxt_l[i]
        x = fixed[a]
        rest = prefix[a + 1] - prefix[i + 1]
        top = seg_max_l[i + 1]
        fut_lo = max(x - rest, 2.0 * top - rest - x)
        fut_hi = x + rest
        lo = max(tri_lo, fut_lo)
        hi = min(tri_hi, fut_hi)
        if lo > hi:
            if lo - hi > ANCHOR_SLACK * tol:
                raise infeasible(i, lo, hi)
            lo = hi = 0.5 * (lo + hi)
        if lo < floor < hi:
            lo = floor
        value = pick(i, lo, hi, tri_lo, tri_hi, fut_lo, fut_hi, a)
        d[i] = min(max(value, lo), hi)
    return np.asarray(d)


def anchor_outside(index: int, value: float) -> ConstructionError:
    """The error for an anchor `d[index] = value` outside its triangle interval."""
    return ConstructionError(f"anchor d[{index}] = {value!r} outside its triangle interval")


def infeasible(index: int, lo: float, hi: float) -> ConstructionError:
    """The error for a diagonal `d[index]` whose feasible interval `[lo, hi]` is empty."""
    return ConstructionError(f"no feasible diagonal at index {index}: [{lo!r}, {hi!r}]")


def faces(L: np.ndarray, floor: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which triangles can degenerate, and where (planner-math.md: the faces F_j).

    Returns `width (m-2,)`, `x (m-2,)`, `y (m-2,)`: triangle j (index j-1) can be degenerate
    with `d[j-1] = x`, `d[j] = y` (both at least `floor`) iff `width >= 0`; `x, y` is the
    middle of the widest of the three ways (`y = x + L[j]`, `y = x - L[j]`, `y = L[j] - x`).
    """
    m = L.size
    c = L[1:-1]
    pre_sum = np.cumsum(L)[:-2]  # sum L[0..j-1] for j = 1..m-2
    pre_max = np.maximum.accumulate(L)[:-2]
    suf_sum = np.cumsum(L[::-1])[::-1][2:]  # sum L[j+1..m-1]
    suf_max = np.maximum.accumulate(L[::-1])[::-1][2:]
    x_lo = np.maximum(0.0, 2 * pre_max - pre_sum)
    x_hi = pre_sum
    y_lo = np.maximum(0.0, 2 * suf_max - suf_sum)
    y_hi = suf_sum
    # ranges of y for each way, intersected with the reach of the tail and the floor
    ways = [
        (np.maximum.reduce([x_lo + c, y_lo, c + floor]), np.minimum(x_hi + c, y_hi)),
        (np.maximum.reduce([np.maximum(x_lo, c) - c, y_lo, np.full_like(c, floor)]),
         np.minimum(x_hi - c, y_hi)),
        (np.maximum.reduce([c - np.minimum(x_hi, c), y_lo, np.full_like(c, floor)]),
         np.minimum(c - np.maximum(x_lo, floor), y_hi)),
    ]
    widths = np.stack([hi - lo for lo, hi in ways])
    best = np.argmax(widths, axis=0)
    cols = np.arange(m - 2)
    lo = np.stack([w[0] for w in ways])[best, cols]
    hi = np.stack([w[1] for w in ways])[best, cols]
    y = 0.5 * (lo + hi)
    x = np.choose(best, [y - c, y + c, c - y])
    width = widths[best, cols] + INTERVAL_TOL * float(L.sum())
    return width, x, y


#: Link orders `candidate_orders` tries.
ORDER_TRIES = 12


def candidate_orders(lengths: np.ndarray) -> Iterator[np.ndarray]:
    """Link orders to try: loop order from the base, loop order from the longest link, then
    seeded random permutations (closure does not depend on the order of the links)."""
    n = lengths.size
    yield np.arange(n)
    longest = int(np.argmax(lengths))
    if longest:
        yield np.roll(np.arange(n), -longest)
    rng = np.random.default_rng(20260101)
    for _ in range(ORDER_TRIES - 2):
        yield rng.permutation(n)


def random_point(L: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random point of reachable-distance space for a chart's unit lengths `L (m,)`: diagonals
    `(m-1,)`, each uniform in its feasible interval given the ones before (O(m)), and triangle
    signs `(m-2,)` (int8, +1 or -1)."""
    u = rng.random(L.size).tolist()

    def pick(i: int, lo: float, hi: float, tri_lo: float, tri_hi: float, fut_lo: float, fut_hi: float,
             anchor: int) -> float:
        return lo + u[i] * (hi - lo)

    return build_point(L, pick), rng.choice(np.array([-1, 1], dtype=np.int8), size=L.size - 2)
