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


def _down(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, -_INF)


def _up(x: np.ndarray) -> np.ndarray:
    return np.nextafter(x, _INF)


def mul_bounds(alo, ahi, blo, bhi) -> tuple[np.ndarray, np.ndarray]:
    """Outward-rounded bounds of the product of `[alo, ahi]` and `[blo, bhi]` (unbounded for 0 x inf)."""
    with np.errstate(invalid="ignore", over="ignore"):
        p, q, r, t = alo * blo, alo * bhi, ahi * blo, ahi * bhi
        lo = np.minimum(np.minimum(p, q), np.minimum(r, t))
        hi = np.maximum(np.maximum(p, q), np.maximum(r, t))
    bad = np.isnan(lo) | np.isnan(hi)
    if bad.any():
        return np.where(bad, -_INF, _down(lo)), np.where(bad, _INF, _up(hi))
    return _down(lo), _up(hi)


def _scale(lo, hi, c: float) -> tuple[np.ndarray, np.ndarray]:
    """Outward-rounded bounds of `[lo, hi] * c` for a float `c`."""
    with np.errstate(invalid="ignore", over="ignore"):
        a, b = (lo * c, hi * c) if c >= 0 else (hi * c, lo * c)
    return _down(a), _up(b)


class Box:
    """Enclosures `[lo, hi]` of values and `[dlo, dhi]` of their derivatives (arrays of one shape)."""

    __slots__ = ("lo", "hi", "dlo", "dhi")

    def __init__(self, lo, hi, dlo, dhi) -> None:
        self.lo, self.hi, self.dlo, self.dhi = lo, hi, dlo, dhi

    @classmethod
    def variable(cls, lo: np.ndarray, hi: np.ndarray) -> Box:
        """The input itself over `[lo, hi]` (derivative 1)."""
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        one = np.ones_like(lo)
        return cls(lo, hi, one, one)

    def __add__(self, other: Box | float | np.ndarray) -> Box:
        if isinstance(other, Box):
            return Box(_down(self.lo + other.lo), _up(self.hi + other.hi), _down(self.dlo + other.dlo),
                       _up(self.dhi + other.dhi))
        return Box(_down(self.lo + other), _up(self.hi + other), self.dlo, self.dhi)

    __radd__ = __add__

    def __neg__(self) -> Box:
        return Box(-self.hi, -self.lo, -self.dhi, -self.dlo)

    def __sub__(self, other: Box | float | np.ndarray) -> Box:
        return self + (-other)

    def __rsub__(self, other: float | np.ndarray) -> Box:
        return (-self) + other

    def __mul__(self, other: Box | float | np.ndarray) -> Box:
        if isinstance(other, Box):
            lo, hi = mul_bounds(self.lo, self.hi, other.lo, other.hi)
            a_lo, a_hi = mul_bounds(self.dlo, self.dhi, other.lo, other.hi)
            b_lo, b_hi = mul_bounds(self.lo, self.hi, other.dlo, other.dhi)
            return Box(lo, hi, _down(a_lo + b_lo), _up(a_hi + b_hi))
        if isinstance(other, float | int):
            lo, hi = _scale(self.lo, self.hi, float(other))
            dlo, dhi = _scale(self.dlo, self.dhi, float(other))
            return Box(lo, hi, dlo, dhi)
        c = np.asarray(other, dtype=float)
        lo, hi = mul_bounds(self.lo, self.hi, c, c)
        dlo, dhi = mul_bounds(self.dlo, self.dhi, c, c)
        return Box(lo, hi, dlo, dhi)

    __rmul__ = __mul__

    def sqr(self) -> Box:
        """The square, tighter than `self * self`."""
        lo2, hi2 = self.lo * self.lo, self.hi * self.hi
        lo = np.where(self.lo >= 0, lo2, np.where(self.hi <= 0, hi2, 0.0))
        hi = np.maximum(lo2, hi2)
        dlo, dhi = mul_bounds(self.lo, self.hi, self.dlo, self.dhi)
        return Box(np.where(lo > 0, _down(lo), 0.0), _up(hi), _down(2.0 * dlo), _up(2.0 * dhi))

    def __truediv__(self, other: Box | float) -> Box:
        if not isinstance(other, Box):
            return self * (1.0 / np.asarray(other, dtype=float)) if np.all(np.asarray(other) != 0) else _unbounded(self)
        inv = reciprocal(other)
        return self * inv

    def contains_zero(self) -> np.ndarray:
        return (self.lo <= 0.0) & (self.hi >= 0.0)

    def derivative_nonzero(self) -> np.ndarray:
        return (self.dlo > 0.0) | (self.dhi < 0.0)


def _unbounded(b: Box) -> Box:
    inf = np.full(np.shape(b.lo), _INF)
    return Box(-inf, inf, -inf, inf)


def reciprocal(b: Box) -> Box:
    """1 / b (unbounded where b holds 0)."""
    zero = b.contains_zero()
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        lo = np.where(zero, -_INF, _down(1.0 / b.hi))
        hi = np.where(zero, _INF, _up(1.0 / b.lo))
        # d(1/x) = -dx / x^2, x^2 >= min(lo^2, hi^2) when 0 is outside
        x2lo = np.where(zero, 0.0, _down(np.minimum(b.lo * b.lo, b.hi * b.hi)))
        x2hi = np.where(zero, _INF, _up(np.maximum(b.lo * b.lo, b.hi * b.hi)))
        inv2lo = np.where(x2hi > 0, _down(1.0 / x2hi), 0.0)
        inv2hi = np.where(x2lo > 0, _up(1.0 / x2lo), _INF)
    dlo, dhi = mul_bounds(-b.dhi, -b.dlo, inv2lo, inv2hi)
    return Box(lo, hi, dlo, dhi)


def sqrt0(b: Box) -> Box:
    """sqrt(max(b, 0)): the square root of the part of `b` that is not negative; its derivative
    is unbounded where that part reaches 0."""
    lo = np.maximum(b.lo, 0.0)
    hi = np.maximum(b.hi, 0.0)
    slo = np.where(lo > 0, _down(np.sqrt(lo)), 0.0)
    shi = _up(np.sqrt(hi))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv_lo = np.where(shi > 0, _down(0.5 / shi), 0.0)
        inv_hi = np.where(slo > 0, _up(0.5 / slo), _INF)
    dlo, dhi = mul_bounds(b.dlo, b.dhi, inv_lo, inv_hi)
    flat = (b.dlo == 0) & (b.dhi == 0)
    return Box(slo, shi, np.where(flat, 0.0, dlo), np.where(flat, 0.0, dhi))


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
    lo, hi = _trig_bounds(b.lo, b.hi, False)
    slo, shi = _trig_bounds(b.lo, b.hi, True)
    dlo, dhi = mul_bounds(-shi, -slo, b.dlo, b.dhi)
    return Box(lo, hi, dlo, dhi)


def sin(b: Box) -> Box:
    """sin of the input (derivative cos)."""
    lo, hi = _trig_bounds(b.lo, b.hi, True)
    clo, chi = _trig_bounds(b.lo, b.hi, False)
    dlo, dhi = mul_bounds(clo, chi, b.dlo, b.dhi)
    return Box(lo, hi, dlo, dhi)
