"""Input checks shared by the public functions: shapes, finiteness, closure, options.

Each check converts once with `np.asarray(x, dtype=float)` and raises a narrow
`PlannerError` subclass whose message names the argument and echoes what it got; the error's
`field` is that argument. The numbers come from `planner.contract`.
"""

from __future__ import annotations

import math

import numpy as np

from planner.contract import ANGLE_TOL, INPUT_CLOSURE_TOL, MAX_STEP_RANGE, STRATEGIES
from planner.errors import ConfigurationError, LengthsError, OptionError

from .geometry import TWO_PI, closure_residual


def as_lengths(lengths: object, name: str = "lengths") -> np.ndarray:
    """Return `lengths` as a float array of shape `(n,)`, `n >= 3`, every entry positive and
    finite, their sum finite and not so large that the longest is lost in it. No ratio of
    lengths is refused here: a plan refuses a tiny link only when it fails because of it
    (`planner.loop.plan`)."""
    try:
        arr = np.asarray(lengths, dtype=float)
    except (TypeError, ValueError) as exc:
        raise LengthsError(f"`{name}` must be a list of numbers: {exc}", name) from None
    if arr.ndim != 1:
        raise LengthsError(f"expected `{name}` of shape (n,), got {arr.shape}", name)
    if arr.size < 3:
        raise LengthsError(f"`{name}` needs at least 3 links, got {arr.size}", name)
    total = float(arr.sum())
    if not math.isfinite(total) or not (arr > 0).all():  # one test on the way of good lengths
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise LengthsError(f"`{name}[{bad[0]}]` is {arr[bad[0]]}: lengths must be finite", name)
        bad = np.flatnonzero(arr <= 0)
        if bad.size:
            raise LengthsError(f"`{name}[{bad[0]}]` is {arr[bad[0]]}: lengths must be positive", name)
    if not math.isfinite(total) or float(arr.max()) / total == 0.0:
        raise LengthsError(f"`{name}` span too many orders of magnitude: their sum is {arr.sum()!r}", name)
    return arr


def as_configuration(theta: object, n: int, name: str, finite: bool = True) -> np.ndarray:
    """Return `theta` as a float array of shape `(n,)`, finite unless `finite` is False (then
    `check_closes` tells: a non-finite angle makes the residual NaN, and it names the angle)."""
    try:
        arr = np.asarray(theta, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"`{name}` must be a list of numbers: {exc}", name) from None
    if arr.shape != (n,):
        raise ConfigurationError(f"expected `{name}` of shape ({n},), got {arr.shape}", name)
    if finite and not np.isfinite(arr).all():
        _not_finite(arr, name)
    return arr


def _not_finite(arr: np.ndarray, name: str) -> None:
    """Raise naming `arr`'s first angle that is not finite, if it has one."""
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ConfigurationError(f"`{name}[{bad[0]}]` is {arr[bad[0]]}: angles must be finite", name)


def check_closes(lengths: np.ndarray, theta: np.ndarray, name: str) -> float:
    """Raise unless `theta` closes to `INPUT_CLOSURE_TOL` (a non-finite angle is named first);
    return its relative residual."""
    res = float(closure_residual(lengths, theta))
    if not res <= INPUT_CLOSURE_TOL:
        _not_finite(theta, name)
        raise ConfigurationError(
            f"`{name}` does not close: relative closure residual {res:.3e} > {INPUT_CLOSURE_TOL:.0e} "
            "(|sum_i l_i (cos theta_i, sin theta_i)| / sum_i l_i)",
            name,
        )
    return res


def check_same_base(start: np.ndarray, goal: np.ndarray) -> None:
    """Raise unless start and goal share the base angle (link 0) modulo 2 pi (the goal is at fault)."""
    diff = abs(math.remainder(float(goal[0]) - float(start[0]), TWO_PI))  # wrapped to [-pi, pi]
    if diff > ANGLE_TOL:
        raise ConfigurationError(
            f"`start[0]` = {float(start[0])!r} and `goal[0]` = {float(goal[0])!r} differ by {diff:.3e} rad: "
            "the base (link 0) is fixed, so start and goal must share its angle",
            "goal",
        )


def check_max_step(max_step: object) -> float:
    """Return `max_step` as a float in `MAX_STEP_RANGE`."""
    try:
        value = float(max_step)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise OptionError(f"`max_step` must be a number, got {max_step!r}", "max_step") from None
    lo, hi = MAX_STEP_RANGE
    if not lo <= value <= hi:
        raise OptionError(f"`max_step` must be in [{lo:g}, {hi:g}] radians, got {max_step!r}", "max_step")
    return value


def check_strategy(strategy: object) -> str:
    """Return `strategy` if it is one of `STRATEGIES`."""
    if strategy not in STRATEGIES:
        raise OptionError(f"`strategy` must be one of {STRATEGIES}, got {strategy!r}", "strategy")
    return str(strategy)
