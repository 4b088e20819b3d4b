"""Exceptions raised by the planner: one base class, narrow subclasses per cause.

Every error carries `field`, the name of the argument (or request field) that is wrong, so a
caller such as the HTTP service can point at it without parsing the message. Errors survive
pickling (they cross process boundaries in the service's worker pool) with their field.
"""

from __future__ import annotations

__all__ = [
    "FieldError",
    "PlannerError",
    "LengthsError",
    "ConfigurationError",
    "OptionError",
    "PathError",
    "ConstructionError",
    "WorkLimitError",
]


class FieldError(ValueError):
    """A ValueError that names the argument at fault: the base of the planner's and the
    refiner's errors.

    field: the argument (e.g. "start", "max_step", "path"), or None when no single one is;
    a subclass may set `default_field`.
    """

    default_field: str | None = None

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field if field is not None else self.default_field

    def __reduce__(self):
        return (type(self), (str(self), self.field))


class PlannerError(FieldError):
    """Base class of every error the planner raises on purpose."""


class LengthsError(PlannerError):
    """The link lengths are malformed or admit no configuration."""

    default_field = "lengths"


class ConfigurationError(PlannerError):
    """A configuration (start, goal, theta) has the wrong shape, is not finite or does not close."""


class OptionError(PlannerError):
    """An option (max_step, strategy, ...) is outside its allowed range."""


class PathError(PlannerError):
    """A path breaks the path contract (`planner.check_path`): shape, closure, steps, base,
    component or ends."""

    default_field = "path"


class ConstructionError(PlannerError):
    """The planner could not build a path that passes its own checks.

    Raised instead of returning a path that leaves the configuration space, or instead of a
    false "no path": existence is decided by the topology, so this means a degenerate input
    (for example a configuration with a vanishing partial sum in every link order tried).
    It is an internal failure, not the caller's: the service answers it 500.
    """


class WorkLimitError(PlannerError):
    """The answer would pass a work limit the caller set (`plan(max_samples=...)`): `limit` and
    the `estimate` reached when the planner stopped (a lower bound of what was needed)."""

    default_field = "max_step"

    def __init__(self, message: str, field: str | None = None, limit: int = 0, estimate: int = 0) -> None:
        super().__init__(message, field)
        self.limit, self.estimate = limit, estimate

    def __reduce__(self):
        return (type(self), (str(self), self.field, self.limit, self.estimate))
