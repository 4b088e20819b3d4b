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

import numpy as np

from planner._blocks import for_blocks
from planner.errors import ConstructionError

from .chart import Chart
from .geometry import triangle_rotation, wrap
from .sampling import Segments

#: Chebyshev points (minus one) at which the gap is computed exactly.
GAP_NODES = 24


def torus_segment(chart: Chart, long_units: tuple[int, ...], x: np.ndarray, g: np.ndarray) -> Segments:
    """evaluate(which, u) of the one segment from configuration `x (n,)` to `g (n,)` over the
    units of `chart` (`which` is all 0).

    `long_units` are the chart positions of the three long units; x and g must lie in the
    same component.
    """
    m = chart.m

    def directions(theta: np.ndarray) -> np.ndarray:
        v = chart.unit_vectors(theta)
        return np.arctan2(v[:, 1], v[:, 0])

    unit_of_link, offsets, base_angle = chart.unit_of_link, chart.offsets, chart.base_angle
    base_unit = int(unit_of_link[0])
    a = base_unit if base_unit in long_units else min(long_units)
    b, c = (u for u in long_units if u != a)
    shorts = np.array([u for u in range(m) if u not in long_units], dtype=int)
    phi_x, phi_g = directions(x), directions(g)
    elbow_x = np.sign(np.sin(phi_x[c] - phi_x[b]))
    elbow_g = np.sign(np.sin(phi_g[c] - phi_g[b]))
    if elbow_x != elbow_g or elbow_x == 0:
        raise ConstructionError("torus move between different components")
    psi_x = wrap(phi_x[shorts] - phi_x[a])
    psi_g = wrap(phi_g[shorts] - phi_g[a])
    delta = wrap(psi_g - psi_x)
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
