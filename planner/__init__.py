"""nbar planner: complete motion planning for planar closed chains of revolute joints.

Its rooms (docs/development.md has the map): `planner.loop`, the paper's complete planner for
single loops; `planner.obstacles`, the obstacle model, the certified check, the certificates and
the searches; `planner.dynamics`; `planner.mechanism`, the designer's model. This module names
their public API.

`Linkage(lengths)` is the validated linkage (topology, closure residuals, components,
projection, joint positions, the path check), `Mechanism` the designer's description (pivots,
named joints, limits, coupler points, goals by driven joints; `planner.mechanism`); `topology(lengths)` and
`component(lengths, theta)` give the Kapovich-Millson structure of the configuration space;
`plan(lengths, start, goal)` decides whether start and goal are connected and returns an exact
path made of accordion-moves, a four-bar move or the torus move. `check_path` is the path
contract (its numbers are in `planner.contract`), which the planner, the refiner and the
service all apply. `planner.random` draws seeded random problems, `planner.drawing` draws linkages and joint
angles (matplotlib); `closure_residual`, `project_closure`, `joint_angles` and `wrap` are the
small geometric helpers. `Obstacles` are points, discs and convex polygons in the planner's
frame; `check_clearance` certifies a path clear of them between samples too, and
`winding_numbers` gives the joint polygon's winding number about each (which no collision-free
motion changes).
"""

from .contract import (
    ANGLE_TOL,
    DEFAULT_MAX_STEP,
    DEFAULT_STRATEGY,
    INPUT_CLOSURE_TOL,
    MAX_STEP_RANGE,
    MIN_LINK_RATIO,
    PATH_CLOSURE_TOL,
    STEP_RTOL,
    STRATEGIES,
)
from .errors import (
    ConfigurationError,
    ConstructionError,
    FieldError,
    LengthsError,
    OptionError,
    PathError,
    PlannerError,
    WorkLimitError,
)
from .loop import (
    KINDS,
    Linkage,
    Move,
    MoveKind,
    PlanResult,
    Topology,
    check_path,
    closure_residual,
    component,
    joint_angles,
    project_closure,
    topology,
    wrap,
)
from .mechanism import CouplerPoint, DriveError, Mechanism, MechanismError
from .obstacles import (
    DEFAULT_SEARCH_SECONDS,
    Clearance,
    CollisionError,
    Obstacle,
    ObstacleError,
    Obstacles,
    check_clearance,
    winding_numbers,
)
from .planning import plan

__all__ = [
    "ANGLE_TOL",
    "Clearance",
    "CollisionError",
    "DEFAULT_MAX_STEP",
    "DEFAULT_SEARCH_SECONDS",
    "DEFAULT_STRATEGY",
    "INPUT_CLOSURE_TOL",
    "KINDS",
    "MAX_STEP_RANGE",
    "MIN_LINK_RATIO",
    "PATH_CLOSURE_TOL",
    "STEP_RTOL",
    "STRATEGIES",
    "ConfigurationError",
    "ConstructionError",
    "CouplerPoint",
    "DriveError",
    "FieldError",
    "LengthsError",
    "Linkage",
    "Mechanism",
    "MechanismError",
    "Move",
    "MoveKind",
    "Obstacle",
    "ObstacleError",
    "Obstacles",
    "OptionError",
    "PathError",
    "PlanResult",
    "PlannerError",
    "Topology",
    "WorkLimitError",
    "check_clearance",
    "check_path",
    "closure_residual",
    "component",
    "joint_angles",
    "plan",
    "project_closure",
    "topology",
    "winding_numbers",
    "wrap",
]
