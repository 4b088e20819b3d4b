"""Exceptions raised by the refiner: one base class, narrow subclasses per cause.

Like the planner's, every error is a `planner.errors.FieldError`: it carries `field` (the
argument at fault, or None) and survives pickling with it.
"""

from __future__ import annotations

from planner.errors import FieldError

__all__ = ["RefineError", "PathError", "RefineOptionError"]


class RefineError(FieldError):
    """Base class of every error the refiner raises on purpose."""

    @classmethod
    def of(cls, exc: FieldError) -> RefineError:
        """Another layer's input error `exc` as this class, with its message and field."""
        return cls(str(exc), exc.field)


class PathError(RefineError):
    """The input path is malformed or not a valid motion (does not close, jumps, wrong ends)."""

    default_field = "path"


class RefineOptionError(RefineError):
    """An option or limit is outside its allowed range."""
