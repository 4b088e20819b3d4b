"""nbar planner: complete motion planning for planar closed chains of revolute joints.

`topology(lengths)` and `component(lengths, theta)` give the Kapovich-Millson structure of the
configuration space; `plan(lengths, start, goal)` decides whether start and goal are connected
and returns an exact path made of accordion-moves, a four-bar move or the torus move.
`planner.random` draws seeded random problems; `closure_residual`, `project_closure` and
`wrap` are the small geometric helpers the refiner shares.
"""

from ._geometry import closure_residual, project_closure, wrap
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
    "closure_residual",
    "component",
    "plan",
    "project_closure",
    "topology",
    "wrap",
]
