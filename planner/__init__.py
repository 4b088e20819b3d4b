"""nbar planner: complete motion planning for planar closed chains of revolute joints.

`topology(lengths)` and `component(lengths, theta)` give the Kapovich-Millson structure of the
configuration space; `plan(lengths, start, goal)` decides whether start and goal are connected
and returns an exact path made of accordion-moves, a four-bar move or the torus move.
`planner.random` draws seeded random problems.
"""

from ._plan import Move, PlanResult, plan
from ._topology import KINDS, Topology, component, topology
from .errors import (
    ConfigurationError,
    ConstructionError,
    LengthsError,
    OptionError,
    PlannerError,
)

__all__ = [
    "KINDS",
    "ConfigurationError",
    "ConstructionError",
    "LengthsError",
    "Move",
    "OptionError",
    "PlanResult",
    "PlannerError",
    "Topology",
    "component",
    "plan",
    "topology",
]
