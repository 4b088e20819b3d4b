"""Velocity and acceleration analysis of a linkage (linkages.md section 5): the first and second
derivatives of every point and coordinate along a motion of the inputs, exact, by evaluating the
same constructions (`Construction.evaluate`) on second-order jets (forward-mode automatic
differentiation: a value, its first and its second derivative, elementwise over samples).

At a dead point a dyad's square root has an unbounded derivative in the inputs although the motion
is smooth in its own length; `planner.linkages.timing` takes the derivatives there from both sides
of it instead.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .construct import Construction, Ops

__all__ = ["Jet", "coordinate_rates", "point_rates"]


class Jet:
    """A value `v` with its first and second derivatives `d`, `dd` in one parameter (arrays that
    broadcast together)."""

    __slots__ = ("v", "d", "dd")
    __array_ufunc__ = None  # numpy defers `array * jet` to `Jet.__rmul__`

    def __init__(self, v: Any, d: Any, dd: Any) -> None:
        self.v, self.d, self.dd = v, d, dd

    def __add__(self, o: Any) -> Jet:
        if isinstance(o, Jet):
            return Jet(self.v + o.v, self.d + o.d, self.dd + o.dd)
        return Jet(self.v + o, self.d, self.dd)

    __radd__ = __add__

    def __neg__(self) -> Jet:
        return Jet(-self.v, -self.d, -self.dd)

    def __sub__(self, o: Any) -> Jet:
        return self + (-o)

    def __rsub__(self, o: Any) -> Jet:
        return (-self) + o

    def __mul__(self, o: Any) -> Jet:
        if isinstance(o, Jet):
            return Jet(self.v * o.v, self.v * o.d + self.d * o.v, self.v * o.dd + 2.0 * self.d * o.d + self.dd * o.v)
        return Jet(self.v * o, self.d * o, self.dd * o)

    __rmul__ = __mul__


def _sqr(x: Any) -> Any:
    return x * x


def _sqrt0(x: Any) -> Any:
    if not isinstance(x, Jet):
        return np.sqrt(np.maximum(x, 0.0))
    r = np.sqrt(np.maximum(x.v, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        h = 0.5 / r
        return Jet(r, x.d * h, x.dd * h - x.d * x.d * h * h * h * 2.0)


def _inv(x: Any) -> Any:
    if not isinstance(x, Jet):
        return 1.0 / x
    with np.errstate(divide="ignore"):
        r = 1.0 / x.v
    return Jet(r, -x.d * r * r, (2.0 * x.d * x.d * r - x.dd) * r * r)


def _cos(x: Any) -> Any:
    if not isinstance(x, Jet):
        return np.cos(x)
    c, s = np.cos(x.v), np.sin(x.v)
    return Jet(c, -s * x.d, -c * x.d * x.d - s * x.dd)


def _sin(x: Any) -> Any:
    if not isinstance(x, Jet):
        return np.sin(x)
    c, s = np.cos(x.v), np.sin(x.v)
    return Jet(s, c * x.d, -s * x.d * x.d + c * x.dd)


JETS = Ops(0.0, _sqrt0, _sqr, _inv, _cos, _sin)


def _parts(value: Any, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A jet's (or a constant's) value and derivatives, each `(k,)`."""
    if isinstance(value, Jet):
        return tuple(np.broadcast_to(np.asarray(x, dtype=float), (k,)) for x in (value.v, value.d, value.dd))  # type: ignore[return-value]
    v = np.broadcast_to(np.asarray(value, dtype=float), (k,))
    return v, np.zeros(k), np.zeros(k)


def point_rates(construction: Construction, inputs: np.ndarray, direction: np.ndarray, signs: np.ndarray,
                curvature: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every point `(K, P, 2)` and its first and second derivatives, along the inputs moving from
    `inputs` `(K, a)` with velocity `direction` `(K, a)` and acceleration `curvature` `(K, a)`
    (default none), with sign vectors `signs` `(K, m)`. Non-finite derivatives where a step is
    exactly in line."""
    U = np.atleast_2d(np.asarray(inputs, dtype=float))
    D = np.broadcast_to(np.asarray(direction, dtype=float), U.shape)
    DD = np.zeros(U.shape) if curvature is None else np.broadcast_to(np.asarray(curvature, dtype=float), U.shape)
    K = U.shape[0]
    sg = np.broadcast_to(np.asarray(signs, dtype=float), (K, len(construction.signed)))
    jets = [Jet(U[:, i], D[:, i], DD[:, i]) for i in range(U.shape[1])]
    with np.errstate(invalid="ignore", over="ignore"):
        pts, _ = construction.evaluate(jets, [sg[:, i] for i in range(sg.shape[1])], JETS)
    out = np.empty((3, K, len(pts), 2))
    for p, (x, y) in enumerate(pts):
        out[:, :, p, 0] = _parts(x, K)
        out[:, :, p, 1] = _parts(y, K)
    return out[0], out[1], out[2]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ki,ki->k", a, b)


def coordinate_rates(construction: Construction, direction: np.ndarray, X: np.ndarray, dX: np.ndarray, ddX: np.ndarray,
                     curvature: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The first and second derivatives `(K, c)` of the coordinates (`sampling.coordinate_names`)
    along the inputs' velocity `direction` and acceleration `curvature` `(K, a)` (default none),
    from the points' derivatives `(K, P, 2)`."""
    L = construction.linkage
    K = X.shape[0]
    d1 = [np.asarray(direction, dtype=float).reshape(K, -1)]
    d2 = [np.zeros((K, len(L.inputs))) if curvature is None else np.asarray(curvature, dtype=float).reshape(K, -1)]
    a1, a2 = np.empty((K, len(L.links))), np.empty((K, len(L.links)))
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for c, lk in enumerate(L.links):
            a, b = construction.angle_points(lk.name)
            v, dv, ddv = X[:, b] - X[:, a], dX[:, b] - dX[:, a], ddX[:, b] - ddX[:, a]
            n2 = _dot(v, v)
            w = _cross(v, dv)
            a1[:, c] = w / n2
            a2[:, c] = _cross(v, ddv) / n2 - 2.0 * w * _dot(v, dv) / (n2 * n2)
        d1.append(a1)
        d2.append(a2)
        for j in (j for j in L.joints if j.slider):
            k = L.index(j.name)
            (o, e), (do, de) = L.slider_line(j.name, X), L.slider_line(j.name, dX, rates=True)
            ddo, dde = L.slider_line(j.name, ddX, rates=True)
            r, dr, ddr = X[:, k] - o, dX[:, k] - do, ddX[:, k] - ddo
            d1.append((_dot(dr, e) + _dot(r, de))[:, None])
            d2.append((_dot(ddr, e) + 2.0 * _dot(dr, de) + _dot(r, dde))[:, None])
    return np.column_stack(d1), np.column_stack(d2)

