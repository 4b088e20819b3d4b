"""The mechanism model's errors: a malformed description, and a driven goal no closed
configuration reaches."""

from __future__ import annotations

from planner.errors import PlannerError

__all__ = ["DriveError", "MechanismError"]


class MechanismError(PlannerError):
    """A mechanism description (pivots, joint names, limits, coupler points) is malformed."""

    default_field = "mechanism"


class DriveError(PlannerError):
    """No closed configuration has the driven joints' values (or the continuation to it failed)."""

    default_field = "goal"
