"""Exceptions raised by the planner: one base class, narrow subclasses per cause."""

from __future__ import annotations

__all__ = [
    "PlannerError",
    "LengthsError",
    "ConfigurationError",
    "OptionError",
    "ConstructionError",
]


class PlannerError(ValueError):
    """Base class of every error the planner raises on purpose."""


class LengthsError(PlannerError):
    """The link lengths are malformed or admit no configuration."""


class ConfigurationError(PlannerError):
    """A configuration (start, goal, theta) has the wrong shape, is not finite or does not close."""


class OptionError(PlannerError):
    """An option (max_step, strategy, ...) is outside its allowed range."""


class ConstructionError(PlannerError):
    """The planner could not build a path that passes its own checks.

    Raised instead of returning a path that leaves the configuration space, or instead of a
    false "no path": existence is decided by the topology, so this means a degenerate input
    (for example a configuration with a vanishing partial sum in every link order tried).
    """
