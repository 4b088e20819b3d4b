"""Interval arithmetic with a first derivative (forward mode), rounded outward, vectorised: the
certificate behind circuits and dead points (linkages.md section 3).

`Box(lo, hi, dlo, dhi)` encloses a function's values and its derivative in the input over an
interval of the input, elementwise over numpy arrays. Every operation rounds its bounds outward
by one ulp (two for cos and sin, whose library results are within an ulp), so an enclosure holds
whatever the rounding of the float evaluation. Where a derivative is unbounded (the square root
at 0) its bounds are infinite.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Box", "cos", "mul_bounds", "reciprocal", "sin", "sqrt0"]

_INF = np.inf
#: Where each bound rounds: the lower one down, the upper one up (by the bounds' number of axes).
_OUTS = {nd: np.array([-_INF, _INF]).reshape((2,) + (1,) * (nd - 1)) for nd in range(1, 8)}


def _down(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, -_INF)


def _up(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, _INF)


def _outward(nd: int) -> np.ndarray:
    out = _OUTS.get(nd)
    return np.array([-_INF, _INF]).reshape((2,) + (1,) * (nd - 1)) if out is None else out


def _out(b: np.ndarray) -> np.ndarray:
    """Bounds `(2, ...)` rounded outward by an ulp."""
    return np.nextafter(b, _outward(b.ndim))


def _product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Outward-rounded bounds `(2, ...)` of the product of intervals `a` and `b` (each `(2, ...)`),
    unbounded where a bound is 0 x inf."""
    with np.errstate(invalid="ignore", over="ignore"):
        p = a[:, None] * b[None, :]
    p = p.reshape((4,) + p.shape[2:])
    out = np.empty((2,) + p.shape[1:])
    np.min(p, axis=0, out=out[0])
    np.max(p, axis=0, out=out[1])
    if np.isnan(out).any():
        out = np.where(np.isnan(out).any(axis=0), _outward(out.ndim), out)
    return np.nextafter(out, _outward(out.ndim), out=out)


def mul_bounds(alo, ahi, blo, bhi) -> tuple[np.ndarray, np.ndarray]:
    """Outward-rounded bounds of the product of `[alo, ahi]` and `[blo, bhi]` (unbounded for 0 x inf)."""
    a = np.stack(np.broadcast_arrays(alo, ahi, blo, bhi))
    out = _product(a[:2], a[2:])
    return out[0], out[1]


def _pair(lo, hi) -> np.ndarray:
    return np.stack(np.broadcast_arrays(np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)))


class Box:
    """Enclosures of values `v` `(2, ...)` ([lo, hi]) and of their derivatives `d` `(2, ...)`."""

    __slots__ = ("v", "d")

    def __init__(self, v: np.ndarray, d: np.ndarray) -> None:
        self.v, self.d = v, d

    @classmethod
    def of(cls, lo, hi, dlo: float = 0.0, dhi: float = 0.0) -> Box:
        """Values in `[lo, hi]` (arrays of one shape), derivatives in `[dlo, dhi]` (default: a
        constant in the parameter)."""
        v = _pair(lo, hi)
        d = np.stack([np.full(v.shape[1:], float(dlo)), np.full(v.shape[1:], float(dhi))])
        return cls(v, d)

    @classmethod
    def variable(cls, lo: np.ndarray, hi: np.ndarray) -> Box:
        """The input itself over `[lo, hi]` (derivative 1)."""
        v = _pair(lo, hi)
        return cls(v, np.ones_like(v))

    lo = property(lambda self: self.v[0])
    hi = property(lambda self: self.v[1])
    dlo = property(lambda self: self.d[0])
    dhi = property(lambda self: self.d[1])

    def __add__(self, other: Box | float | np.ndarray) -> Box:
        if isinstance(other, Box):
            return Box(_out(self.v + other.v), _out(self.d + other.d))
        return Box(_out(self.v + np.asarray(other, dtype=float)), self.d)

    __radd__ = __add__

    def __neg__(self) -> Box:
        return Box(-self.v[::-1], -self.d[::-1])

    def __sub__(self, other: Box | float | np.ndarray) -> Box:
        return self + (-other)

    def __rsub__(self, other: float | np.ndarray) -> Box:
        return (-self) + other

    def __mul__(self, other: Box | float | np.ndarray) -> Box:
        if isinstance(other, Box):
            v = _product(self.v, other.v)
            d = _out(_product(self.d, other.v) + _product(self.v, other.d))
            return Box(v, d)
        if isinstance(other, float | int):
            f = float(other)
            with np.errstate(invalid="ignore", over="ignore"):
                v, d = (self.v * f, self.d * f) if f >= 0 else (self.v[::-1] * f, self.d[::-1] * f)
            return Box(_out(v), _out(d))
        c = np.asarray(other, dtype=float)
        cc = np.stack([c, c])
        return Box(_product(self.v, cc), _product(self.d, cc))

    __rmul__ = __mul__

    def sqr(self) -> Box:
        """The square, tighter than `self * self`."""
        lo, hi = self.v[0], self.v[1]
        lo2, hi2 = lo * lo, hi * hi
        low = np.where(lo >= 0, lo2, np.where(hi <= 0, hi2, 0.0))
        v = _out(np.stack([low, np.maximum(lo2, hi2)]))
        v[0] = np.maximum(v[0], 0.0)
        return Box(v, _product(self.v, self.d) * 2.0)

    def __truediv__(self, other: Box | float) -> Box:
        if not isinstance(other, Box):
            return self * (1.0 / np.asarray(other, dtype=float)) if np.all(np.asarray(other) != 0) else _unbounded(self)
        return self * reciprocal(other)

    def contains_zero(self) -> np.ndarray:
        return (self.v[0] <= 0.0) & (self.v[1] >= 0.0)

    def derivative_nonzero(self) -> np.ndarray:
        return (self.d[0] > 0.0) | (self.d[1] < 0.0)


def _unbounded(b: Box) -> Box:
    inf = np.full(b.v.shape, _INF)
    inf[0] = -_INF
    return Box(inf, inf.copy())


def reciprocal(b: Box) -> Box:
    """1 / b (unbounded where b holds 0)."""
    zero = b.contains_zero()
    lo, hi = b.v[0], b.v[1]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        v = np.stack([np.where(zero, -_INF, _down(1.0 / hi)), np.where(zero, _INF, _up(1.0 / lo))])
        # d(1/x) = -dx / x^2, x^2 >= min(lo^2, hi^2) when 0 is outside
        x2lo = np.where(zero, 0.0, _down(np.minimum(lo * lo, hi * hi)))
        x2hi = np.where(zero, _INF, _up(np.maximum(lo * lo, hi * hi)))
        inv2 = np.stack([np.where(x2hi > 0, _down(1.0 / x2hi), 0.0), np.where(x2lo > 0, _up(1.0 / x2lo), _INF)])
    return Box(v, _product(-b.d[::-1], inv2))


def sqrt0(b: Box) -> Box:
    """sqrt(max(b, 0)): the square root of the part of `b` that is not negative; its derivative
    is unbounded where that part reaches 0."""
    lo = np.maximum(b.v[0], 0.0)
    hi = np.maximum(b.v[1], 0.0)
    slo = np.where(lo > 0, _down(np.sqrt(lo)), 0.0)
    shi = _up(np.sqrt(hi))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv = np.stack([np.where(shi > 0, _down(0.5 / shi), 0.0), np.where(slo > 0, _up(0.5 / slo), _INF)])
    d = _product(b.d, inv)
    flat = (b.d[0] == 0) & (b.d[1] == 0)
    return Box(np.stack([slo, shi]), np.where(flat, 0.0, d))


def _trig_bounds(lo: np.ndarray, hi: np.ndarray, sine: bool) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of cos (or sin) over `[lo, hi]`, any width: the ends' values, and +-1 where a
    maximum or minimum may lie inside (decided with a margin, so a doubt widens the bound)."""
    f = np.sin if sine else np.cos
    a, b = f(lo), f(hi)
    low, high = np.minimum(a, b), np.maximum(a, b)
    two_pi = 2.0 * np.pi
    peak = np.pi / 2 if sine else 0.0  # the maxima at peak + 2 k pi, the minima at peak + pi + 2 k pi
    eps = 1e-12 * np.maximum(1.0, np.abs(lo))
    k = np.ceil((lo - peak - eps) / two_pi)
    has_max = k * two_pi + peak <= hi + eps
    k = np.ceil((lo - peak - np.pi - eps) / two_pi)
    has_min = k * two_pi + peak + np.pi <= hi + eps
    margin = 4e-16 * np.maximum(1.0, np.abs(hi))
    return (np.where(has_min, -1.0, np.maximum(low - margin, -1.0)),
            np.where(has_max, 1.0, np.minimum(high + margin, 1.0)))


def cos(b: Box) -> Box:
    """cos of the input (the input's own Box: derivative 1, so d cos = -sin)."""
    lo, hi = _trig_bounds(b.v[0], b.v[1], False)
    slo, shi = _trig_bounds(b.v[0], b.v[1], True)
    return Box(np.stack([lo, hi]), _product(np.stack([-shi, -slo]), b.d))


def sin(b: Box) -> Box:
    """sin of the input (derivative cos)."""
    lo, hi = _trig_bounds(b.v[0], b.v[1], True)
    clo, chi = _trig_bounds(b.v[0], b.v[1], False)
    return Box(np.stack([lo, hi]), _product(np.stack([clo, chi]), b.d))
