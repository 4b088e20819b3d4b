"""A planned linkage path in its own length (linkages.md section 5): the path parameter `s`, the
length of the motion in joint space (angles in radians, lengths in longest links), and the exact
first and second derivatives in `s` of every coordinate and point at every sample, from the
velocity analysis (`planner.linkages.rates`) along the path's straight legs in the inputs.

The input is not the parameter: it turns back at a dead point, where its derivative vanishes while
the motion goes on. At such a sample (and wherever the path's legs meet) the derivatives are taken
on each side: exactly at the sample, or where a step is in line there (its derivative in the inputs
unbounded), `EDGE` of the input's scale into each leg, carried back to the sample along the curve
(first order) and averaged: the motion is smooth in `s`, so the two sides then agree to the square
of that short distance. Where the two sides' directions differ the path has a
corner (legs of a grid plan meeting at an angle): a timing stops there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .construct import Construction
from .rates import coordinate_rates, point_rates
from .sampling import angle_columns, coordinates, unit_scale

__all__ = ["PathRates", "curve_rates", "path_rates"]

#: How far into a leg, in units of the input (radians; longest links), the derivatives at a sample
#: with a step in line are taken: the error of their mean is of this order.
EDGE = 1e-8
#: Two sides' unit directions differing by more than this make a corner.
CORNER = 1e-6


@dataclass(frozen=True)
class PathRates:
    """A path in its own length. `s` `(K,)` from 0; `Q` `(K, c)` the coordinates, `X` `(K, P, 2)`
    the points; `dQ`, `ddQ` `(2, K, c)` and `dX`, `ddX` `(2, K, P, 2)` their first and second
    derivatives in `s` arriving at (index 0) and leaving (index 1) each sample, which differ only
    at a `corner` (sample indices, ascending; the path's ends are not listed)."""

    s: np.ndarray
    Q: np.ndarray
    X: np.ndarray
    dQ: np.ndarray
    ddQ: np.ndarray
    dX: np.ndarray
    ddX: np.ndarray
    corners: tuple[int, ...]

    @property
    def segments(self) -> list[tuple[int, int]]:
        """The stretches between corners, `(first, last)` sample indices."""
        cuts = [0, *self.corners, self.s.size - 1]
        return [(a, b) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b > a]


def _input_scale(construction: Construction) -> np.ndarray:
    return np.array([1.0 if i.kind == "crank" else construction.longest for i in construction.linkage.inputs])


def _in_s(construction: Construction, g: np.ndarray, U: np.ndarray, D: np.ndarray, signs: np.ndarray,
          DD: np.ndarray | None = None):
    """Derivatives in the path's length at inputs `U` `(k, a)` moving along `D` `(k, a)` (with
    acceleration `DD`, default none) with signs `(k, m)`: the points `(k, P, 2)`, the coordinates'
    `(k, c)` first and second derivatives, the points' first and second."""
    X, dXw, ddXw = point_rates(construction, U, D, signs, DD)
    dQw, ddQw = coordinate_rates(construction, D, X, dXw, ddXw, DD)
    sw = np.sqrt(((dQw * g) ** 2).sum(axis=1))
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        dQ = dQw / sw[:, None]
        sww = ((dQ * g) * (ddQw * g)).sum(axis=1)
        ddQ = (ddQw - dQ * sww[:, None]) / (sw * sw)[:, None]
        dX = dXw / sw[:, None, None]
        ddX = (ddXw - dX * sww[:, None, None]) / (sw * sw)[:, None, None]
    return X, dQ, ddQ, dX, ddX


def _finite(*arrays: np.ndarray) -> np.ndarray:
    return np.logical_and.reduce([np.isfinite(a).reshape(a.shape[0], -1).all(axis=1) for a in arrays])


def path_rates(construction: Construction, U: np.ndarray, signs: np.ndarray, Q: np.ndarray, X: np.ndarray) -> PathRates:
    """The path with inputs `U` `(K, a)`, sign vectors `signs` `(K, m)`, coordinates `Q` `(K, c)`
    (unwrapped) and points `X` `(K, P, 2)`, made of straight legs in the inputs (every plan's
    path), in its own length. `K >= 2`."""
    U = np.asarray(U, dtype=float)
    K = U.shape[0]
    g = 1.0 / unit_scale(construction)
    scale = _input_scale(construction)
    step = np.diff(U, axis=0) / scale
    norm = np.sqrt((step ** 2).sum(axis=1))
    unit = np.zeros_like(step)
    moving = norm > 0
    unit[moving] = step[moving] / norm[moving, None]
    # per sample, the unit direction of the inputs arriving and leaving (an end: its one leg's)
    arrive = np.concatenate([unit[:1], unit])
    leave = np.concatenate([unit, unit[-1:]])
    flat = construction.signs_at(X)[1].any(axis=1)
    sides = []
    # the signs of the step arriving at sample i are sample i's, of the step leaving it sample i + 1's
    # (`sampling.join` gives a junction the signs of the leg before it)
    for side, direction, near in ((0, arrive, np.arange(K)), (1, leave, np.r_[np.arange(1, K), K - 1])):
        sg = signs[near]
        _, dQ, ddQ, dX, ddX = _in_s(construction, g, U, direction * scale, sg)
        bad = np.flatnonzero(flat | ~_finite(dQ, ddQ, dX, ddX))
        if bad.size:  # a step in line: just inside the leg, carried back to the sample
            inward = -1.0 if side == 0 else 1.0
            Ue = U[bad] + inward * EDGE * direction[bad] * scale
            Xe, *fixed = _in_s(construction, g, Ue, direction[bad] * scale, sg[bad])
            gap = coordinates(construction, Ue, Xe) - Q[bad]
            gap = np.where(angle_columns(construction), np.angle(np.exp(1j * gap)), gap)
            delta = -inward * np.sqrt(((gap * g) ** 2).sum(axis=1))  # the sample's s less the edge's
            fixed[0] = fixed[0] + delta[:, None] * fixed[1]
            fixed[2] = fixed[2] + delta[:, None, None] * fixed[3]
            for arr, val in zip((dQ, ddQ, dX, ddX), fixed, strict=True):
                arr[bad] = val
        sides.append((dQ, ddQ, dX, ddX))
    dQ, ddQ, dX, ddX = (np.stack([a, b]) for a, b in zip(*sides, strict=True))
    differ = np.sqrt((((dQ[0] - dQ[1]) * g) ** 2).sum(axis=1))
    corners = tuple(int(i) for i in np.flatnonzero(differ > CORNER) if 0 < i < K - 1)
    smooth = np.ones(K, dtype=bool)
    smooth[list(corners)] = False
    for arr in (dQ, ddQ, dX, ddX):  # one value where the motion is smooth: the mean of the sides
        mean = 0.5 * (arr[0, smooth] + arr[1, smooth])
        arr[0, smooth] = arr[1, smooth] = mean
    s = np.concatenate([[0.0], np.cumsum(_arcs(Q, g, dQ))])
    return PathRates(s, Q, X, dQ, ddQ, dX, ddX, corners)


def curve_rates(construction: Construction, U: np.ndarray, dU: np.ndarray, ddU: np.ndarray, signs: np.ndarray,
                Q: np.ndarray, X: np.ndarray) -> PathRates:
    """A smooth motion of the inputs in its own length: inputs `U` `(K, a)` with their first and
    second derivatives in any parameter `dU`, `ddU` `(K, a)`, signs `(K, m)` (no step in line
    anywhere), coordinates `Q` `(K, c)` (unwrapped) and points `X` `(K, P, 2)`. No corners."""
    g = 1.0 / unit_scale(construction)
    _, dQ, ddQ, dX, ddX = _in_s(construction, g, U, dU, signs, ddU)
    dQ, ddQ, dX, ddX = (np.stack([a, a]) for a in (dQ, ddQ, dX, ddX))
    s = np.concatenate([[0.0], np.cumsum(_arcs(Q, g, dQ))])
    return PathRates(s, Q, X, dQ, ddQ, dX, ddX, ())


def _arcs(Q: np.ndarray, g: np.ndarray, dQ: np.ndarray) -> np.ndarray:
    """Each step's length `(K - 1,)`: its chord in the metric, lengthened as a circular arc between
    the unit directions leaving its first sample and arriving at its second."""
    chord = np.sqrt(((np.diff(Q, axis=0) * g) ** 2).sum(axis=1))
    cos = np.clip(((dQ[1, :-1] * g) * (dQ[0, 1:] * g)).sum(axis=1), -1.0, 1.0)
    half = 0.5 * np.arccos(cos)
    with np.errstate(invalid="ignore", divide="ignore"):
        stretch = np.where(half > 1e-8, half / np.sin(half), 1.0 + half * half / 6.0)
    return chord * stretch
