"""The three-long-link move (paper section 3.1): a geodesic of the torus of short links.

With long units A, B, C the short units are independent cranks: their angles relative to A are
interpolated linearly (shortest way round), and B, C follow by two-link inverse kinematics
with the elbow sign of the component, which therefore never changes along the move.

The gap that B and C must close, `A + sum_j l_j exp(i psi_j(t))`, is an entire function of t
whose frequencies are at most pi (each `|delta_j| <= pi`). It is computed exactly at
`GAP_NODES + 1` Chebyshev points and interpolated in between (barycentric formula): the
interpolation error is below 1e-20 of the total length (the Chebyshev coefficients decay like
`(pi/4)^k / k!`), far below the rounding of the sum itself, so a sample costs no
trigonometric function per short link. With at most `GAP_NODES` short units the sum itself is
cheaper and is used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner._blocks import for_blocks
from planner.core import kernels
from planner.errors import ConstructionError

from .chart import Chart
from .geometry import triangle_rotation, wrap
from .sampling import KERNEL_RULES, Sampling, Segments, kernel_answer, pilot_parameters, sample_segments

#: Chebyshev points (minus one) at which the gap is computed exactly.
GAP_NODES = 24


@dataclass(frozen=True)
class _Geodesic:
    """The torus move from `x` to `g` in a chart: the short units `shorts (ns,)` at angles
    `psi_x + u delta` relative to the long unit `a`, the long units `b`, `c` following by
    two-link inverse kinematics with the component's `elbow` (+1 or -1)."""

    a: int
    b: int
    c: int
    shorts: np.ndarray
    psi_x: np.ndarray
    delta: np.ndarray
    elbow: float


def _geodesic(chart: Chart, long_units: tuple[int, ...], x: np.ndarray, g: np.ndarray) -> _Geodesic:
    def directions(theta: np.ndarray) -> np.ndarray:
        v = chart.unit_vectors(theta)
        return np.arctan2(v[:, 1], v[:, 0])

    base_unit = int(chart.unit_of_link[0])
    a = base_unit if base_unit in long_units else min(long_units)
    b, c = (u for u in long_units if u != a)
    shorts = np.array([u for u in range(chart.m) if u not in long_units], dtype=np.intp)
    phi_x, phi_g = directions(x), directions(g)
    elbow_x = np.sign(np.sin(phi_x[c] - phi_x[b]))
    elbow_g = np.sign(np.sin(phi_g[c] - phi_g[b]))
    if elbow_x != elbow_g or elbow_x == 0:
        raise ConstructionError("torus move between different components")
    psi_x = wrap(phi_x[shorts] - phi_x[a])
    psi_g = wrap(phi_g[shorts] - phi_g[a])
    return _Geodesic(a, b, c, shorts, psi_x, wrap(psi_g - psi_x), float(elbow_x))


def sample_torus(chart: Chart, long_units: tuple[int, ...], x: np.ndarray, g: np.ndarray,
                 sampling: Sampling) -> np.ndarray:
    """The samples `(K, n)` of the torus move from `x (n,)` to `g (n,)` (both in one component)
    over the units of `chart`, `long_units` the chart positions of the three long units: the
    `sample_segments` of its one segment (`_evaluator`), in one call of the compiled core where
    it runs and the gap is summed exactly (at most `GAP_NODES` short units)."""
    core = kernels()
    geo = _geodesic(chart, long_units, x, g)
    if core is None or geo.shorts.size > GAP_NODES:
        return sample_segments(_evaluator(chart, geo), 1, chart.link_lengths.size, sampling)[0]
    L = chart.unit_lengths
    _, unit_of_link, offsets = chart.kernel_arrays
    pilot = pilot_parameters(1, unit_of_link.size)
    status, rows, _, used, u, step = core.sample_torus(
        geo.shorts, np.ascontiguousarray(geo.psi_x, dtype=float), np.ascontiguousarray(geo.delta, dtype=float),
        np.ascontiguousarray(L[geo.shorts], dtype=float), float(L[geo.a]), float(L[geo.b]), float(L[geo.c]), geo.elbow,
        geo.a, geo.b, geo.c, chart.m, unit_of_link, offsets, float(chart.base_angle), pilot, sampling.max_step,
        sampling.used, -1 if sampling.max_samples is None else sampling.max_samples, KERNEL_RULES)
    return kernel_answer(sampling, status, rows, used, u, step)


def _evaluator(chart: Chart, geo: _Geodesic) -> Segments:
    """evaluate(which, u) of the one segment, the geodesic `geo` in `chart` (numpy; `which` is all 0)."""
    m = chart.m
    unit_of_link, offsets, base_angle = chart.unit_of_link, chart.offsets, chart.base_angle
    a, b, c, shorts, psi_x, delta, elbow_x = geo.a, geo.b, geo.c, geo.shorts, geo.psi_x, geo.delta, geo.elbow
    unit_lengths = chart.unit_lengths
    la, lb, lc = unit_lengths[a], unit_lengths[b], unit_lengths[c]
    ls = unit_lengths[shorts]

    def far_end(t: np.ndarray) -> np.ndarray:
        """A + the short units at parameters `t (K,)`, exactly: `(K,)` complex."""
        psi = psi_x[None, :] + t[:, None] * delta[None, :]
        return la + np.einsum("kj,j->k", np.cos(psi), ls) + 1j * np.einsum("kj,j->k", np.sin(psi), ls)

    nodes = 0.5 - 0.5 * np.cos(np.linspace(0.0, np.pi, GAP_NODES + 1))  # Chebyshev points on [0, 1]
    far_nodes = far_end(nodes)
    weights = np.ones(GAP_NODES + 1)
    weights[1::2] = -1.0
    weights[[0, -1]] *= 0.5
    n = chart.link_lengths.size

    def interpolated(u: np.ndarray) -> np.ndarray:
        """`far_end(u)` by barycentric interpolation at the Chebyshev points."""
        diff = u[:, None] - nodes[None, :]
        rows, cols = np.nonzero(diff == 0.0)
        diff[rows] = 1.0
        frac = weights / diff
        frac[rows] = 0.0
        frac[rows, cols] = 1.0  # at a node: its exact value
        return (frac @ far_nodes) / frac.sum(axis=1)

    # with fewer short units than points, the exact sum is the cheaper one
    gap = far_end if shorts.size <= GAP_NODES else interpolated

    def evaluate(which: np.ndarray, u: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        far = gap(u)
        gx, gy = -far.real, -far.imag
        cos, sin = triangle_rotation(np.hypot(gx, gy), lb, lc)
        phi_b = np.arctan2(gy, gx) - elbow_x * np.arctan2(sin, cos)
        phi_c = np.arctan2(gy - lb * np.sin(phi_b), gx - lb * np.cos(phi_b))
        theta = np.empty((u.size, n)) if out is None else out

        def block(lo: int, hi: int) -> None:
            phi = np.empty((hi - lo, m))
            phi[:, a] = 0.0
            phi[:, shorts] = psi_x + u[lo:hi, None] * delta
            phi[:, b] = phi_b[lo:hi]
            phi[:, c] = phi_c[lo:hi]
            out = theta[lo:hi]
            np.add(phi if chart.identity else phi[:, unit_of_link], offsets, out=out)
            out += base_angle - out[:, :1]

        for_blocks(u.size, n, block)
        return theta

    return evaluate
