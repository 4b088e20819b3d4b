"""The margins a refined path keeps, stated once: how far from singular configurations, how far
from the other component (three long links), and the joint limits; as bounds on the knots and
as checks of every dense sample.

The singularity distance `d` is the mechanism report's (`planner.mechanism.singularity_distance`):
`d^2 = 4 det(J J^T) / W^2 = 1 - (P^2 + Q^2) / W^2` in [0, 1], with `J` the closure Jacobian in the
non-base angles, `P = sum w cos 2 theta`, `Q = sum w sin 2 theta`, `w = l^2` and `W = sum w`
(base excluded): 0 exactly at a singular configuration, independent of the lengths' scale.
Every sample of a refined path keeps `det(J J^T)` at `singular_margin` of its smallest value over
the input, and at least the floor, as far as the ends allow:

    d >= max(sqrt(singular_margin) * min d over the input, min(singular_floor, d at start, d at goal))

so the relative margin keeps the input's distance from the singular set, and the absolute floor
moves a path that touches the set (non-generic lengths, like the Fig. 1 six-bars' flat
configurations) away from it. With three long links the component cross product keeps
`component_margin` of its smallest value over the input likewise.

The knots may be held to more than the samples (`Tightening`): the samples between knots bulge
by about the square of a knot step times the curvature, so a solve whose samples broke a margin
is repeated with its knots further in.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

import planner
from planner.mechanism import singularity_distance

from ._paths import largest_steps

#: Relative slack of the margin checks (and radians for the joint limits), above what Ipopt
#: leaves with `constr_viol_tol = tol` (plus 1e-12 for a bound of 0).
MARGIN_TOL = 1e-6


def below(value: float, bound: float) -> bool:
    """Whether `value` is inside a lower `bound` beyond the checks' slack (`MARGIN_TOL`)."""
    return value < bound - MARGIN_TOL * abs(bound) - 1e-12
#: Each further solve keeps the knots this many times the samples' last shortfall further in.
TIGHTEN = 3.0


def distance(lengths: np.ndarray, path: np.ndarray) -> np.ndarray:
    """The singularity distance `d (K,)` of each configuration of `path (K, n)`."""
    return singularity_distance(planner.Linkage(lengths), path)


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
    where: str = "sample"

    @property
    def gap(self) -> float:
        return abs(self.required - self.value)

    def describe(self) -> str:
        if self.kind == "joint":
            return f"the joint limits at {self.where} {self.sample} ({self.value:.3g} rad past one)"
        what = "singularity distance" if self.kind == "singularity" else "component cross product"
        return f"the {self.kind} margin at {self.where} {self.sample} ({what} {self.value:.3g}, needs {self.required:.3g})"


@dataclass(frozen=True)
class Margins:
    """The per-request bounds.

    knot_step: radians between knots. sel_a, sel_b `(n,)`, sign: the two long links and the
    component (sign 0 without three long links). cross_min, singular_min: what every sample
    keeps (the distance `d`); cross_knots, singular_knots: what the knots keep (at least as much).
    w_total: W.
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
        d = distance(L, reference)
        relative = float(np.sqrt(singular_margin)) * float(d.min())
        floor = min(singular_floor, float(d[0]), float(d[-1]))
        singular_min = max(relative, floor)
        lo, hi = (None, None) if joint_bounds is None else joint_bounds
        return cls(knot_step_bound(init, knot_step), sel_a, sel_b, sign, cross_min,
                   min(cross_min + tightening.cross, 1.0), singular_min, min(singular_min + tightening.singular, 1.0),
                   float((L[1:] ** 2).sum()), floor > relative, lo, hi)

    def without_floor(self, linkage: planner.Linkage, reference: np.ndarray, singular_margin: float) -> Margins:
        """The same bounds with the singularity margin relative only (the floor given up)."""
        relative = float(np.sqrt(singular_margin)) * float(distance(linkage.lengths, reference).min())
        return replace(self, singular_min=relative, singular_knots=relative, floor_active=False)

    @property
    def spread_max(self) -> float:
        """The knots' bound on P^2 + Q^2 (their `singular_knots`)."""
        return self.w_total**2 * (1.0 - self.singular_knots**2)

    def broken(self, lengths: np.ndarray, inner: np.ndarray) -> str | None:
        """Which knot bound the interior knots `inner (N-2, n)` break (beyond `MARGIN_TOL`, what a
        converged Ipopt may leave), or None."""
        cross = self.sign * np.sin(inner @ self.sel_b - inner @ self.sel_a)
        if self.sign != 0 and below(float(cross.min()), self.cross_knots):
            return f"the component margin (cross product {cross.min():.3g} < {self.cross_knots:.3g})"
        d = distance(lengths, inner)
        if below(float(d.min()), self.singular_knots):
            return f"the singularity margin (distance {d.min():.3g} < {self.singular_knots:.3g})"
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

    def shortfall(self, lengths: np.ndarray, path: np.ndarray, where: str = "sample") -> Shortfall | None:
        """The worst row of `path (K, n)` (its samples, or knots) inside the singularity or
        component margin, or None."""
        if self.sign != 0:
            cross = self.sign * np.sin(path @ self.sel_b - path @ self.sel_a)
            k = int(np.argmin(cross))
            if below(float(cross[k]), self.cross_min):
                return Shortfall("component", k, float(cross[k]), self.cross_min, where)
        d = distance(lengths, path)
        k = int(np.argmin(d))
        if below(float(d[k]), self.singular_min):
            return Shortfall("singularity", k, float(d[k]), self.singular_min, where)
        return None

    def tightened(self, tightening: Tightening, short: Shortfall) -> Tightening:
        """`tightening` with the knots held `TIGHTEN` times `short`'s gap further in."""
        extra = TIGHTEN * short.gap
        if short.kind == "singularity":
            return replace(tightening, singular=tightening.singular + extra, margin_rows=True)
        if short.kind == "component":
            return replace(tightening, cross=tightening.cross + extra, margin_rows=True)
        return replace(tightening, joint=tightening.joint + extra)
