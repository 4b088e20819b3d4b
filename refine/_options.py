"""Validated options and limits of the refiner; scalar or per-joint limits broadcast here.

`RefineOptions` is the one statement of the refiner's defaults and ranges: the service's
request models and the command line read them from here (`RANGES` and the dataclass defaults).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

import planner

from .errors import RefineOptionError

#: option -> (low, high, integer, low end open): the allowed values of each RefineOptions field.
RANGES: dict[str, tuple[float, float, bool, bool]] = {
    "knots": (3, 2000, True, False),
    "max_step": (*planner.MAX_STEP_RANGE, False, False),
    "velocity_weight": (0.0, 1e3, False, False),
    "knot_step": (0.0, np.pi / 2, False, True),
    "singular_margin": (0.0, 0.999, False, False),
    "singular_floor": (0.0, 0.7, False, False),
    "component_margin": (0.0, 0.999, False, False),
    "time_limit_s": (0.0, 3600.0, False, True),
    "max_iter": (1, 10000, True, False),
    "tol": (1e-14, 1e-2, False, False),
}


#: The solvers of the smoothing NLP: "structured" (refine._structured, Newton on the problem's
#: block structure, Ipopt when it fails), "ipopt" (the CasADi transcription), "auto" (the
#: measured choice, `_solve.AUTO_STRUCTURED`: today the structured solver at every size).
SOLVERS = ("auto", "structured", "ipopt")
#: When the margin rows are in the NLP: "as_needed" (only when the margin-free optimum breaks a
#: margin) or "always" (at every knot from the start: the formulation before the structured solver).
MARGINS = ("as_needed", "always")


def _number(name: str, value: object) -> float:
    lo, hi, integer, open_low = RANGES[name]
    kind = "an integer" if integer else "a number"
    interval = f"{'(' if open_low else '['}{lo:g}, {hi:g}]"
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise RefineOptionError(f"`{name}` must be {kind} in {interval}, got {value!r}", name) from None
    inside = (lo < x if open_low else lo <= x) and x <= hi
    if not inside or (integer and x != int(x)):
        raise RefineOptionError(f"`{name}` must be {kind} in {interval}, got {value!r}", name)
    return float(int(x)) if integer else x


@dataclass(frozen=True)
class RefineOptions:
    """Options of `refine()` (ranges in `RANGES`).

    knots: knots of the transcription (start and goal included), [3, 2000].
    max_step: largest angle change between dense output samples (radians), [1e-4, 1]
        (`planner.contract`).
    velocity_weight: weight of the squared velocity (path length) against the squared
        acceleration in the objective, [0, 1e3].
    knot_step: bound on any angle's change between consecutive knots (radians); raised to 1.25x
        the initial guess's largest knot step where that is larger. (0, pi/2].
    singular_margin: fraction of the input path's smallest closure-Jacobian determinant
        `det(J J^T)` that every dense sample keeps (away from singular configurations), [0, 0.999].
    singular_floor: the singularity distance (the mechanism report's, `refine._margins`) every
        dense sample keeps even where the input touches the singular set, as far as the start
        and goal allow (the smaller of the floor and their own distances); given up, and said,
        when the C-space does not allow it, [0, 0.7].
    component_margin: fraction of the input path's smallest component cross product that every
        dense sample keeps with three long links, [0, 0.999].
    time_limit_s: wall-clock limit of the whole call (planning excluded): checks, build, solve,
        dense sampling and timing, (0, 3600], kept to 20 % + 0.2 s; past it the answer is the
        input path (fallback) or, when only the timing is left, the path untimed.
    max_iter: Ipopt iteration limit, [1, 10000].
    tol: convergence tolerance (Ipopt's, and the structured solver's relative reduced
        gradient), [1e-14, 1e-2].
    solver: one of `SOLVERS`; whichever is used, a failure falls back to Ipopt, and Ipopt's to
        the input path.
    margins: one of `MARGINS`; the guarantees are the same either way.
    """

    knots: int = 64
    max_step: float = planner.DEFAULT_MAX_STEP
    velocity_weight: float = 1e-3
    knot_step: float = 0.3
    singular_margin: float = 0.1
    singular_floor: float = 0.03
    component_margin: float = 0.1
    time_limit_s: float = 30.0
    max_iter: int = 200
    tol: float = 1e-9
    solver: str = "auto"
    margins: str = "as_needed"

    def __post_init__(self) -> None:
        if self.solver not in SOLVERS:
            raise RefineOptionError(f"`solver` must be one of {SOLVERS}, got {self.solver!r}", "solver")
        if self.margins not in MARGINS:
            raise RefineOptionError(f"`margins` must be one of {MARGINS}, got {self.margins!r}", "margins")
        for f in dataclasses.fields(self):
            if f.name not in RANGES:
                continue
            value = _number(f.name, getattr(self, f.name))
            object.__setattr__(self, f.name, int(value) if RANGES[f.name][2] else value)

    def replace(self, **changes: object) -> RefineOptions:
        """A copy with the given fields changed; None values leave a field as it is."""
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise RefineOptionError(f"unknown refine options {unknown}: the options are {sorted(names)}")
        given = {k: v for k, v in changes.items() if v is not None}
        return dataclasses.replace(self, **given) if given else self  # type: ignore[arg-type]


@dataclass(frozen=True)
class Limits:
    """Joint velocity and acceleration limits, each a positive scalar or one per joint `(n,)`;
    `inf` leaves a joint unlimited (at least one joint must be limited); and `torque`, a positive
    scalar or one per actuated joint (needs the mechanism's inertia and actuated joints)."""

    velocity: object = None
    acceleration: object = None
    torque: object = None

    @classmethod
    def of(cls, limits: object) -> Limits:
        """`Limits` from None, a `Limits` or a mapping with "velocity" and "acceleration"."""
        if limits is None:
            return cls()
        if isinstance(limits, Limits):
            return limits
        if isinstance(limits, Mapping):
            unknown = set(limits) - {"velocity", "acceleration", "torque"}
            if unknown:
                raise RefineOptionError(f"`limits` takes 'velocity', 'acceleration' and 'torque', got {sorted(unknown)}",
                                        "limits")
            return cls(limits.get("velocity"), limits.get("acceleration"), limits.get("torque"))
        raise RefineOptionError(f"`limits` must be a dict with 'velocity' and 'acceleration', got {limits!r}", "limits")

    def broadcast(self, n: int) -> tuple[np.ndarray, np.ndarray] | None:
        """Per-joint limits `(n,)`, `(n,)`, or None when no limits are given (unit duration)."""
        if self.velocity is None and self.acceleration is None:
            return None
        if self.velocity is None or self.acceleration is None:
            raise RefineOptionError("give both `limits.velocity` and `limits.acceleration`, or neither", "limits")
        out = []
        for name, value in (("velocity", self.velocity), ("acceleration", self.acceleration)):
            try:
                arr = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                raise RefineOptionError(f"`limits.{name}` must be a number or {n} numbers, got {value!r}", "limits") from None
            if arr.ndim == 0:
                arr = np.full(n, float(arr))
            if arr.shape != (n,):
                raise RefineOptionError(f"expected `limits.{name}` scalar or of shape ({n},), got {arr.shape}", "limits")
            bad = np.flatnonzero(~(arr > 0) | np.isnan(arr))
            if bad.size:
                raise RefineOptionError(f"`limits.{name}[{bad[0]}]` is {arr[bad[0]]}: limits must be positive", "limits")
            if not np.isfinite(arr).any():
                raise RefineOptionError(f"`limits.{name}` leaves every joint unlimited: limit at least one", "limits")
            out.append(arr)
        return out[0], out[1]

    def torques(self, actuated: int) -> np.ndarray | None:
        """The torque limits `(actuated,)` (each > 0, `inf` unlimited), or None without them."""
        if self.torque is None:
            return None
        try:
            arr = np.asarray(self.torque, dtype=float)
        except (TypeError, ValueError):
            raise RefineOptionError(f"`limits.torque` must be a number or {actuated} numbers, got {self.torque!r}",
                                    "limits.torque") from None
        if arr.ndim == 0:
            arr = np.full(actuated, float(arr))
        if arr.shape != (actuated,):
            raise RefineOptionError(f"expected `limits.torque` scalar or one per actuated joint ({actuated}), got "
                                    f"shape {arr.shape}", "limits.torque")
        bad = np.flatnonzero(~(arr > 0) | np.isnan(arr))
        if bad.size:
            raise RefineOptionError(f"`limits.torque[{bad[0]}]` is {arr[bad[0]]}: limits must be positive", "limits.torque")
        if not np.isfinite(arr).any():
            raise RefineOptionError("`limits.torque` leaves every motor unlimited: limit at least one", "limits.torque")
        return arr
