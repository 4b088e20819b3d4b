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
#: Input samples whose distances bound the input's smallest from above (`InputDistance`).
SPOT_CHECKS = 64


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


class InputDistance:
    """The input path's singularity distances as the margins need them: at its ends, and its
    smallest, computed over every sample only when a check needs more than an upper bound (the
    smallest over the ends and `SPOT_CHECKS` evenly spaced samples): on large paths the full
    pass costs as much as a closure check."""

    def __init__(self, lengths: np.ndarray, path: np.ndarray) -> None:
        self.lengths, self.path = lengths, path
        spots = np.unique(np.linspace(0, path.shape[0] - 1, min(path.shape[0], SPOT_CHECKS + 2)).round().astype(int))
        d = distance(lengths, path[spots])
        self.start, self.goal, self.bound = float(d[0]), float(d[-1]), float(d.min())
        self._smallest: float | None = None

    @property
    def smallest(self) -> float:
        """The smallest distance over every sample (computed once)."""
        if self._smallest is None:
            self._smallest = float(distance(self.lengths, self.path).min())
        return self._smallest


@dataclass(frozen=True)
class Margins:
    """The per-request bounds.

    knot_step: radians between knots. sel_a, sel_b `(n,)`, sign: the two long links and the
    component (sign 0 without three long links). cross_min: what every sample keeps of the
    cross product; cross_knots: what the knots keep (at least as much). The singularity
    distance every sample keeps is `max(root * smallest input distance, floor)`, the knots
    `singular_extra` more (`_required`). w_total: W. joint_lo, joint_hi `(n,)`: bounds on the
    knots' raw `theta_i - theta_{i-1}` (None: no joint limits).
    """

    knot_step: float
    sel_a: np.ndarray
    sel_b: np.ndarray
    sign: float
    cross_min: float
    cross_knots: float
    reference: InputDistance
    root: float
    floor: float
    singular_extra: float
    w_total: float
    joint_lo: np.ndarray | None = None
    joint_hi: np.ndarray | None = None

    @classmethod
    def of(cls, linkage: planner.Linkage, init: np.ndarray, reference: np.ndarray, reference_d: InputDistance, *,
           knot_step: float, singular_margin: float, component_margin: float, singular_floor: float,
           tightening: Tightening, joint_bounds: tuple[np.ndarray, np.ndarray] | None = None) -> Margins:
        """Bounds for knots started from `init (N, n)` of the input path `reference (K, n)`, whose
        singularity distances `reference_d` gives."""
        n, L = linkage.n, linkage.lengths
        sel_a, sel_b, sign, cross_min = np.zeros(n), np.zeros(n), 0.0, -1.0
        if linkage.topology.component_links:
            a, b, _ = linkage.topology.component_links
            sel_a[a], sel_b[b] = 1.0, 1.0
            cross = np.sin(reference[:, b] - reference[:, a])
            sign = float(np.sign(cross[0]))
            cross_min = component_margin * float((sign * cross).min())
        floor = min(singular_floor, reference_d.start, reference_d.goal)
        lo, hi = (None, None) if joint_bounds is None else joint_bounds
        return cls(knot_step_bound(init, knot_step), sel_a, sel_b, sign, cross_min, min(cross_min + tightening.cross, 1.0),
                   reference_d, float(np.sqrt(singular_margin)), floor, tightening.singular, float((L[1:] ** 2).sum()),
                   lo, hi)

    def _required(self, extra: float, exact: bool = True) -> float:
        """The singularity distance required, `extra` more (knots); an upper bound unless `exact`."""
        smallest = self.reference.smallest if exact else self.reference.bound
        return min(max(self.root * smallest, self.floor) + extra, 1.0)

    def _inside(self, value: float, extra: float) -> float | None:
        """The requirement (`extra` more) that a distance `value` breaks, or None; the input's
        every sample is looked at only when `value` breaks the upper bound."""
        if not below(value, self._required(extra, exact=False)):
            return None
        required = self._required(extra)
        return required if below(value, required) else None

    @property
    def singular_min(self) -> float:
        """The singularity distance every sample keeps."""
        return self._required(0.0)

    @property
    def floor_active(self) -> bool:
        """Whether the floor, not the relative margin, sets `singular_min`."""
        return self.floor > self.root * self.reference.bound or self.floor > self.root * self.reference.smallest

    @property
    def spread_max(self) -> float:
        """The knots' bound on P^2 + Q^2 (their singularity distance)."""
        return self.w_total**2 * (1.0 - self._required(self.singular_extra) ** 2)

    def broken(self, lengths: np.ndarray, inner: np.ndarray) -> str | None:
        """Which knot bound the interior knots `inner (N-2, n)` break (beyond `MARGIN_TOL`, what a
        converged Ipopt may leave), or None."""
        cross = self.sign * np.sin(inner @ self.sel_b - inner @ self.sel_a)
        if self.sign != 0 and below(float(cross.min()), self.cross_knots):
            return f"the component margin (cross product {cross.min():.3g} < {self.cross_knots:.3g})"
        d = float(distance(lengths, inner).min())
        required = self._inside(d, self.singular_extra)
        if required is not None:
            return f"the singularity margin (distance {d:.3g} < {required:.3g})"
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

    def shortfall(self, lengths: np.ndarray, path: np.ndarray, where: str = "sample",
                  d: np.ndarray | None = None) -> Shortfall | None:
        """The worst row of `path (K, n)` (its samples, or knots) inside the singularity or
        component margin, or None; `d (K,)`: the rows' singularity distances, when known."""
        if self.sign != 0:
            cross = self.sign * np.sin(path @ self.sel_b - path @ self.sel_a)
            k = int(np.argmin(cross))
            if below(float(cross[k]), self.cross_min):
                return Shortfall("component", k, float(cross[k]), self.cross_min, where)
        d = distance(lengths, path) if d is None else d
        k = int(np.argmin(d))
        required = self._inside(float(d[k]), 0.0)
        return None if required is None else Shortfall("singularity", k, float(d[k]), required, where)

    def tightened(self, tightening: Tightening, short: Shortfall) -> Tightening:
        """`tightening` with the knots held `TIGHTEN` times `short`'s gap further in."""
        extra = TIGHTEN * short.gap
        if short.kind == "singularity":
            return replace(tightening, singular=tightening.singular + extra, margin_rows=True)
        if short.kind == "component":
            return replace(tightening, cross=tightening.cross + extra, margin_rows=True)
        return replace(tightening, joint=tightening.joint + extra)
