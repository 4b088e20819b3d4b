"""Exceptions raised by the refiner: one base class, narrow subclasses per cause."""

from __future__ import annotations

__all__ = ["RefineError", "PathError", "RefineOptionError"]


class RefineError(ValueError):
    """Base class of every error the refiner raises on purpose."""


class PathError(RefineError):
    """The input path is malformed or not a valid motion (does not close, jumps, wrong ends)."""


class RefineOptionError(RefineError):
    """An option or limit is outside its allowed range."""
