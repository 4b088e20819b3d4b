"""Sampling a linkage's motion along a straight leg of its inputs (linkages.md section 4, "Samples"):
every sample exact (the constructions at its inputs and signs), no coordinate moving more than
`max_step` between samples (lengths: `max_step` times the longest link), and an end at a dead
point placed with its step exactly in line, so the two assemblies that meet there coincide.

Samples are graded quadratically toward an end at a dead point (where the joints move like the
square root of the inputs' distance to it), sized by a coarse pass, and halved where a step is
still too long. The coarse pass also gives a leg's summed joint motion, which plans compare.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.contract import STEP_RTOL
from planner.errors import ConstructionError, WorkLimitError

from .construct import Construction

__all__ = ["Leg", "LegSampler", "angle_columns", "coordinate_names", "coordinates", "join", "step_sizes", "unit_scale"]

#: Rounds of halving the steps where a coordinate still moves more than `max_step`.
MAX_REFINE_ROUNDS = 80
#: Steps of the coarse pass that sizes a leg's sampling.
COARSE = 32


@dataclass(frozen=True)
class Leg:
    """A straight stretch of the inputs from `p0` to `p1` `(a,)` with sign vector `signs`; `flat0`,
    `flat1`: the step held in line at an end (a dead point there), -1 for none."""

    signs: tuple[int, ...]
    p0: tuple[float, ...]
    p1: tuple[float, ...]
    flat0: int = -1
    flat1: int = -1


def coordinate_names(construction: Construction) -> list[str]:
    """The coordinates of a path: every input (its name), every link's absolute angle
    (`<link>.angle`), every slider's coordinate (`<joint>.s`)."""
    L = construction.linkage
    return [i.name for i in L.inputs] + [f"{lk.name}.angle" for lk in L.links] + \
        [f"{j.name}.s" for j in L.joints if j.slider]


def angle_columns(construction: Construction) -> np.ndarray:
    """Which coordinates are angles `(c,)` bool (the rest are lengths)."""
    L = construction.linkage
    return np.array([i.kind == "crank" for i in L.inputs] + [True] * len(L.links) + [False] * sum(j.slider for j in L.joints))


def coordinates(construction: Construction, u: np.ndarray, X: np.ndarray) -> np.ndarray:
    """The coordinates `(K, c)` at input values `u` `(K, a)` and points `X` `(K, P, 2)`: the inputs
    as given, link angles wrapped to (-pi, pi] (unwrap along a path), slider coordinates."""
    L = construction.linkage
    cols = [np.asarray(u, dtype=float).reshape(X.shape[0], -1)]
    angles = np.empty((X.shape[0], len(L.links)))
    for c, lk in enumerate(L.links):
        a, b = construction.angle_points(lk.name)
        v = X[:, b] - X[:, a]
        angles[:, c] = np.arctan2(v[:, 1], v[:, 0])
    cols.append(angles)
    sliders = [j.name for j in L.joints if j.slider]
    if sliders:
        cols.append(np.column_stack([L.slider_coordinate(name, X) for name in sliders]))
    return np.column_stack(cols)


def unit_scale(construction: Construction) -> np.ndarray:
    """Per coordinate, what `max_step` is measured in: 1 for angles, the longest link for lengths."""
    return np.where(angle_columns(construction), 1.0, construction.longest)


def step_sizes(Q: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Each step's largest coordinate change `(K - 1,)` in units of `max_step` (angles wrapped)."""
    d = np.diff(Q, axis=0)
    d = np.where(scale == 1.0, np.angle(np.exp(1j * d)), d) / scale
    return np.abs(d).max(axis=1) if d.size else np.zeros(0)


def _graded(leg: Leg, t: np.ndarray) -> np.ndarray:
    """The fraction of the leg at parameters `t` in [0, 1], graded quadratically toward an end at a
    dead point, so that uniform steps in `t` are about uniform steps in the coordinates."""
    if leg.flat0 >= 0 and leg.flat1 >= 0:
        w = t * t * (3.0 - 2.0 * t)
    elif leg.flat1 >= 0:
        w = 1.0 - (1.0 - t) ** 2
    elif leg.flat0 >= 0:
        w = t * t
    else:
        w = t.copy()
    w[0], w[-1] = 0.0, 1.0
    return w


class LegSampler:
    """Samples legs, each step within `max_step` (memoised); their summed motion from the coarse pass."""

    def __init__(self, construction: Construction, max_step: float, max_samples: int | None) -> None:
        self.c = construction
        self.max_step = max_step
        self.max_samples = max_samples
        self.scale = unit_scale(construction)
        self.memo: dict[Leg, tuple[np.ndarray, np.ndarray]] = {}
        self.coarse: dict[Leg, np.ndarray] = {}

    def _at(self, leg: Leg, w: np.ndarray, ends: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Inputs `(K, a)`, points and coordinates at fractions `w` of `leg`; with `ends`, `w` runs
        from 0 to 1, and an end at a dead point is placed with its step in line."""
        p0, p1 = np.array(leg.p0), np.array(leg.p1)
        U = p0 + w[:, None] * (p1 - p0)
        if ends:
            U[0], U[-1] = p0, p1
        sg = np.array(leg.signs, dtype=float)
        keep = None
        if ends and (leg.flat0 >= 0 or leg.flat1 >= 0):
            keep = np.ones((w.size, sg.size))
            if leg.flat0 >= 0:
                keep[0, leg.flat0] = 0.0
            if leg.flat1 >= 0:
                keep[-1, leg.flat1] = 0.0
        X, _ = self.c.positions(U, sg, keep=keep)
        return U, X, coordinates(self.c, U, X)

    def _coarse(self, leg: Leg) -> np.ndarray:
        if leg not in self.coarse:
            self.coarse[leg] = self._at(leg, _graded(leg, np.linspace(0.0, 1.0, COARSE + 1)), True)[2]
        return self.coarse[leg]

    def motion(self, leg: Leg) -> float:
        """The leg's summed joint motion (every coordinate's travel, lengths in longest links), from
        the coarse pass (graded toward dead points, where the motion is fastest)."""
        d = np.diff(self._coarse(leg), axis=0)
        d = np.where(self.scale == 1.0, np.angle(np.exp(1j * d)), d) / self.scale
        return float(np.abs(d).sum())

    def sample(self, leg: Leg) -> tuple[np.ndarray, np.ndarray]:
        """Inputs `(K, a)` and points `(K, P, 2)` along `leg`, every coordinate's step within `max_step`."""
        if leg in self.memo:
            return self.memo[leg]
        ratio = float(step_sizes(self._coarse(leg), self.scale).max(initial=0.0)) / self.max_step
        n = max(int(np.ceil(COARSE * ratio * 1.05)), 1)
        if self.max_samples is not None and n + 1 > self.max_samples:
            raise WorkLimitError(f"the path needs more than max_samples = {self.max_samples} samples", "max_samples")
        w = _graded(leg, np.linspace(0.0, 1.0, n + 1))
        U, X, Q = self._at(leg, w, True)
        for _ in range(MAX_REFINE_ROUNDS):
            big = step_sizes(Q, self.scale) > self.max_step * (1.0 - STEP_RTOL)
            if not big.any():
                self.memo[leg] = (U, X)
                return U, X
            if self.max_samples is not None and U.shape[0] + big.sum() > self.max_samples:
                raise WorkLimitError(f"the path needs more than max_samples = {self.max_samples} samples", "max_samples")
            mids = 0.5 * (w[:-1][big] + w[1:][big])
            Um, Xm, Qm = self._at(leg, mids, False)
            where = np.flatnonzero(big) + 1
            w = np.insert(w, where, mids)
            U, X, Q = np.insert(U, where, Um, axis=0), np.insert(X, where, Xm, axis=0), np.insert(Q, where, Qm, axis=0)
        raise ConstructionError(f"sampling the leg from {list(leg.p0)} to {list(leg.p1)} did not bring its steps within "
                                f"max_step = {self.max_step}")


def join(sampler: LegSampler, legs: list[Leg]) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[int]]:
    """The legs' samples joined end to end, each junction's sample once: coordinates `(K, c)` (angles
    unwrapped: a wrapped arc's input jumps a period), points `(K, P, 2)`, signs `(K, m)`, and per
    leg the sample it starts at (for a junction, the sample it shares with the leg before)."""
    Us, Xs, signs, starts = [], [], [], []
    count = 0
    for i, leg in enumerate(legs):
        U, X = sampler.sample(leg)
        if i > 0:
            U, X = U[1:], X[1:]
        starts.append(max(count - 1, 0))
        Us.append(U)
        Xs.append(X)
        signs.append(np.broadcast_to(np.array(leg.signs, dtype=float), (U.shape[0], len(leg.signs))))
        count += U.shape[0]
    U, X = np.concatenate(Us), np.concatenate(Xs)
    c = sampler.c
    Q = coordinates(c, U, X)
    return np.where(angle_columns(c), np.unwrap(Q, axis=0), Q), X, np.concatenate(signs), starts
