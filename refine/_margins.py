"""The margins a refined path keeps, stated once: how far from singular configurations, how far
from the other component (three long links), and the joint limits; as bounds on the knots and
as checks of every dense sample.

The singularity distance of a configuration is `s = 4 det(J J^T) / W^2 = 1 - (P^2 + Q^2) / W^2`
in [0, 1], with `J` the closure Jacobian in the non-base angles, `P = sum w cos 2 theta`,
`Q = sum w sin 2 theta`, `w = l^2` and `W = sum w` (base excluded): 0 exactly at a singular
configuration, independent of the lengths' scale. Every sample of a refined path keeps

    s >= max(singular_margin * min s over the input, min(singular_floor, s at start, s at goal))

so the relative margin keeps the input's distance from the singular set, and the absolute floor
moves a path that touches the set (non-generic lengths, like the Fig. 1 six-bars' flat
configuration) away from it as far as its ends allow. With three long links the component cross
product keeps `component_margin` of its smallest value over the input likewise.

The knots may be held to more than the samples (`Tightening`): the samples between knots bulge
by about the square of a knot step times the curvature, so a solve whose samples broke a margin
is repeated with its knots further in.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

import planner

from ._paths import largest_steps

#: Relative slack of the margin checks (the cross product is in [-1, 1], the distance `s` in
#: [0, 1]), above what Ipopt leaves with `constr_viol_tol = tol`.
MARGIN_TOL = 1e-6
#: Each further solve keeps the knots this many times the samples' last shortfall further in.
TIGHTEN = 3.0


def spread(inner: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """P^2 + Q^2 `(K,)` at configurations `inner (K, n)` (W^2 - 4 det(J J^T))."""
    w2 = (lengths * lengths)[1:]
    return (np.cos(2 * inner[:, 1:]) @ w2) ** 2 + (np.sin(2 * inner[:, 1:]) @ w2) ** 2


def singularity_distance(lengths: np.ndarray, path: np.ndarray) -> np.ndarray:
    """The singularity distance `s (K,)` in [0, 1] of each configuration of `path (K, n)`."""
    w_total = float((lengths[1:] ** 2).sum())
    return np.clip(1.0 - spread(path, lengths) / w_total**2, 0.0, 1.0)


def knot_step_bound(init: np.ndarray, knot_step: float) -> float:
    """The bound on each angle's change between knots of `init (N, n)`: `knot_step`, or more
    when the initial guess itself steps further."""
    return max(knot_step, 1.25 * float(largest_steps(init).max()))


@dataclass(frozen=True)
class Tightening:
    """How much further in than the samples the knots are held: radians inside the joint limits
    (`joint`), singularity distance (`singular`), cross product (`cross`); `margin_rows` asks
    for Ipopt's margin rows from the start (the samples of a margin-free optimum broke one)."""

    joint: float = 1e-4  # the dense samples bulge about 2e-3 rad at 40 knots on the six-bar
    singular: float = 0.0
    cross: float = 0.0
    margin_rows: bool = False


@dataclass(frozen=True)
class Shortfall:
    """The worst sample that breaks a margin: `kind` ("singularity", "component" or "joint"),
    its `sample` index, `value` and `required` bound, and the `gap` between them (>= 0)."""

    kind: str
    sample: int
    value: float
    required: float

    @property
    def gap(self) -> float:
        return abs(self.required - self.value)

    def describe(self) -> str:
        if self.kind == "joint":
            return f"the joint limits at sample {self.sample} ({self.value:.3g} rad past one)"
        what = "singularity distance" if self.kind == "singularity" else "component cross product"
        return f"the {self.kind} margin at sample {self.sample} ({what} {self.value:.3g}, needs {self.required:.3g})"


@dataclass(frozen=True)
class Margins:
    """The per-request bounds.

    knot_step: radians between knots. sel_a, sel_b `(n,)`, sign: the two long links and the
    component (sign 0 without three long links). cross_min, singular_min: what every sample
    keeps; cross_knots, singular_knots: what the knots keep (at least as much). w_total: W.
    floor_active: whether the floor, not the relative margin, sets `singular_min`. joint_lo,
    joint_hi `(n,)`: bounds on the knots' raw `theta_i - theta_{i-1}` (None: no joint limits).
    """

    knot_step: float
    sel_a: np.ndarray
    sel_b: np.ndarray
    sign: float
    cross_min: float
    cross_knots: float
    singular_min: float
    singular_knots: float
    w_total: float
    floor_active: bool
    joint_lo: np.ndarray | None = None
    joint_hi: np.ndarray | None = None

    @classmethod
    def of(cls, linkage: planner.Linkage, init: np.ndarray, reference: np.ndarray, *, knot_step: float,
           singular_margin: float, component_margin: float, singular_floor: float, tightening: Tightening,
           joint_bounds: tuple[np.ndarray, np.ndarray] | None = None) -> Margins:
        """Bounds for knots started from `init (N, n)` of the input path `reference (K, n)`."""
        n, L = linkage.n, linkage.lengths
        sel_a, sel_b, sign, cross_min = np.zeros(n), np.zeros(n), 0.0, -1.0
        if linkage.topology.component_links:
            a, b, _ = linkage.topology.component_links
            sel_a[a], sel_b[b] = 1.0, 1.0
            cross = np.sin(reference[:, b] - reference[:, a])
            sign = float(np.sign(cross[0]))
            cross_min = component_margin * float((sign * cross).min())
        s = singularity_distance(L, reference)
        relative = singular_margin * float(s.min())
        floor = min(singular_floor, float(s[0]), float(s[-1]))
        singular_min = max(relative, floor)
        lo, hi = (None, None) if joint_bounds is None else joint_bounds
        return cls(knot_step_bound(init, knot_step), sel_a, sel_b, sign, cross_min,
                   min(cross_min + tightening.cross, 1.0), singular_min, min(singular_min + tightening.singular, 1.0),
                   float((L[1:] ** 2).sum()), floor > relative, lo, hi)

    def without_floor(self, linkage: planner.Linkage, reference: np.ndarray, singular_margin: float) -> Margins:
        """The same bounds with the singularity margin relative only (the floor given up)."""
        relative = singular_margin * float(singularity_distance(linkage.lengths, reference).min())
        return replace(self, singular_min=relative, singular_knots=relative, floor_active=False)

    @property
    def spread_max(self) -> float:
        """The knots' bound on P^2 + Q^2 (their `singular_knots`)."""
        return self.w_total**2 * (1.0 - self.singular_knots)

    def broken(self, lengths: np.ndarray, inner: np.ndarray) -> str | None:
        """Which knot bound the interior knots `inner (N-2, n)` break (beyond `MARGIN_TOL`, what a
        converged Ipopt may leave), or None."""
        cross = self.sign * np.sin(inner @ self.sel_b - inner @ self.sel_a)
        if self.sign != 0 and cross.min() < self.cross_knots - MARGIN_TOL:
            return f"the component margin (cross product {cross.min():.3g} < {self.cross_knots:.3g})"
        s = singularity_distance(lengths, inner)
        if s.min() < self.singular_knots - MARGIN_TOL:
            return f"the singularity margin (distance {s.min():.3g} < {self.singular_knots:.3g})"
        return self.joint_broken(inner)

    def joint_broken(self, inner: np.ndarray) -> str | None:
        """Which joint limit the knots `inner (N-2, n)` break, or None."""
        if self.joint_lo is None or self.joint_hi is None:
            return None
        q = inner - np.roll(inner, 1, axis=1)
        out = (q < self.joint_lo - MARGIN_TOL) | (q > self.joint_hi + MARGIN_TOL)
        if not out.any():
            return None
        k, i = np.argwhere(out)[0]
        return f"the limits of joint {i} (at knot {k + 1})"

    def shortfall(self, lengths: np.ndarray, path: np.ndarray) -> Shortfall | None:
        """The worst sample of `path (K, n)` inside the singularity or component margin, or None."""
        if self.sign != 0:
            cross = self.sign * np.sin(path @ self.sel_b - path @ self.sel_a)
            k = int(np.argmin(cross))
            if cross[k] < self.cross_min - MARGIN_TOL:
                return Shortfall("component", k, float(cross[k]), self.cross_min)
        s = singularity_distance(lengths, path)
        k = int(np.argmin(s))
        if s[k] < self.singular_min - MARGIN_TOL:
            return Shortfall("singularity", k, float(s[k]), self.singular_min)
        return None

    def tightened(self, tightening: Tightening, short: Shortfall) -> Tightening:
        """`tightening` with the knots held `TIGHTEN` times `short`'s gap further in."""
        extra = TIGHTEN * short.gap
        if short.kind == "singularity":
            return replace(tightening, singular=tightening.singular + extra, margin_rows=True)
        if short.kind == "component":
            return replace(tightening, cross=tightening.cross + extra, margin_rows=True)
        return replace(tightening, joint=tightening.joint + extra)
