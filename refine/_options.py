"""Validated options and limits of the refiner; scalar or per-joint limits broadcast here."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import RefineOptionError


def _number(name: str, value: object, lo: float, hi: float, integer: bool = False) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise RefineOptionError(f"`{name}` must be a number, got {value!r}") from None
    if not lo <= x <= hi or (integer and x != int(x)):
        kind = "an integer" if integer else "a number"
        raise RefineOptionError(f"`{name}` must be {kind} in [{lo:g}, {hi:g}], got {value!r}")
    return x


@dataclass(frozen=True)
class RefineOptions:
    """Options of `refine()`.

    knots: knots of the transcription (start and goal included), [3, 2000].
    max_step: largest angle change between dense output samples (radians), [1e-4, 1].
    velocity_weight: weight of the squared velocity (path length) against the squared
        acceleration in the objective, [0, 1e3].
    knot_step: bound on any angle's change between consecutive knots (radians); raised to 1.25x
        the initial guess's largest knot step where that is larger. (0, pi/2].
    singular_margin: fraction of the initial guess's smallest closure-Jacobian determinant
        every knot must keep (away from singular configurations), [0, 1).
    component_margin: fraction of the initial guess's smallest component cross product every
        knot must keep with three long links, [0, 1).
    time_limit_s: wall-clock limit of the solve, (0, 3600].
    max_iter: Ipopt iteration limit, [1, 10000].
    tol: Ipopt convergence tolerance, [1e-14, 1e-2].
    """

    knots: int = 64
    max_step: float = 0.05
    velocity_weight: float = 1e-3
    knot_step: float = 0.3
    singular_margin: float = 0.1
    component_margin: float = 0.1
    time_limit_s: float = 30.0
    max_iter: int = 200
    tol: float = 1e-9

    def __post_init__(self) -> None:
        object.__setattr__(self, "knots", int(_number("knots", self.knots, 3, 2000, integer=True)))
        object.__setattr__(self, "max_step", _number("max_step", self.max_step, 1e-4, 1.0))
        object.__setattr__(self, "velocity_weight", _number("velocity_weight", self.velocity_weight, 0.0, 1e3))
        object.__setattr__(self, "knot_step", _number("knot_step", self.knot_step, 1e-6, np.pi / 2))
        object.__setattr__(self, "singular_margin", _number("singular_margin", self.singular_margin, 0.0, 0.999))
        object.__setattr__(self, "component_margin", _number("component_margin", self.component_margin, 0.0, 0.999))
        if not float(self.time_limit_s) > 0:
            raise RefineOptionError(f"`time_limit_s` must be a number in (0, 3600], got {self.time_limit_s!r}")
        object.__setattr__(self, "time_limit_s", _number("time_limit_s", self.time_limit_s, 1e-9, 3600))
        object.__setattr__(self, "max_iter", int(_number("max_iter", self.max_iter, 1, 10000, integer=True)))
        object.__setattr__(self, "tol", _number("tol", self.tol, 1e-14, 1e-2))


@dataclass(frozen=True)
class Limits:
    """Joint velocity and acceleration limits, each a positive scalar or one per joint `(n,)`."""

    velocity: object = None
    acceleration: object = None

    def broadcast(self, n: int) -> tuple[np.ndarray, np.ndarray] | None:
        """Per-joint limits `(n,)`, `(n,)`, or None when no limits are given (unit duration)."""
        if self.velocity is None and self.acceleration is None:
            return None
        if self.velocity is None or self.acceleration is None:
            raise RefineOptionError("give both `limits.velocity` and `limits.acceleration`, or neither")
        out = []
        for name, value in (("velocity", self.velocity), ("acceleration", self.acceleration)):
            try:
                arr = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                raise RefineOptionError(f"`limits.{name}` must be a number or {n} numbers, got {value!r}") from None
            if arr.ndim == 0:
                arr = np.full(n, float(arr))
            if arr.shape != (n,):
                raise RefineOptionError(f"expected `limits.{name}` scalar or of shape ({n},), got {arr.shape}")
            bad = np.flatnonzero(~(np.isfinite(arr) & (arr > 0)))
            if bad.size:
                raise RefineOptionError(f"`limits.{name}[{bad[0]}]` is {arr[bad[0]]}: limits must be positive and finite")
            out.append(arr)
        return out[0], out[1]
