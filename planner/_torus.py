"""The three-long-link move (paper section 3.1): a geodesic of the torus of short links.

With long units A, B, C the short units are independent cranks: their angles relative to A are
interpolated linearly (shortest way round), and B, C follow by two-link inverse kinematics
with the elbow sign of the component, which therefore never changes along the move.
"""

from __future__ import annotations

import numpy as np

from ._chart import Chart
from ._geometry import triangle_angle, wrap
from ._sampling import Segment
from .errors import ConstructionError


def torus_segment(chart: Chart, long_units: tuple[int, ...], x: np.ndarray, g: np.ndarray) -> Segment:
    """evaluate(t) from configuration `x (n,)` to `g (n,)` over the units of `chart`.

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

    def evaluate(t: np.ndarray) -> np.ndarray:
        psi = psi_x[None, :] + t[:, None] * delta[None, :]
        gx = -(la + np.cos(psi) @ ls)
        gy = -(np.sin(psi) @ ls)
        gap = np.hypot(gx, gy)
        beta = triangle_angle(gap, lb, lc)
        phi_b = np.arctan2(gy, gx) - elbow_x * beta
        cx = gx - lb * np.cos(phi_b)
        cy = gy - lb * np.sin(phi_b)
        phi = np.empty((t.size, m))
        phi[:, a] = 0.0
        phi[:, shorts] = psi
        phi[:, b] = phi_b
        phi[:, c] = np.arctan2(cy, cx)
        theta = phi[:, unit_of_link] + offsets
        theta += base_angle - theta[:, :1]
        return theta

    return evaluate
