"""The designer's model of a mechanism (api.md, "Mechanisms"): what a request describes, resolved
once, planned, and its answers described as a designer reads them.

`Mechanism` is the single loop given by its pivots (`pivots`): names, joint limits, coupler
points, configurations in every form, goals by driven joints. `Problem.of(description)` resolves
a whole request (the mechanism by `mechanism_of`, units, start and goal, obstacles, mass
properties and motors) and describes an answer's path (series, limits, report, clearance,
dynamics, export tables); `report` holds the singularity distance and the four-bar's
transmission angle and dead points. Another kind of mechanism is another class beside
`Mechanism`, picked by `mechanism_of` from its description's keys.
"""

from .errors import DriveError, MechanismError
from .pivots import ASSEMBLIES, CouplerPoint, Mechanism, wrap_joint
from .problem import TIME_UNIT, Problem, is_linkage, mechanism_of, problem_of
from .report import DEAD_POINT_TOL, dead_points, four_bar_report, singularity_distance

__all__ = ["ASSEMBLIES", "DEAD_POINT_TOL", "TIME_UNIT", "CouplerPoint", "DriveError", "Mechanism", "MechanismError", "Problem",
           "dead_points", "four_bar_report", "is_linkage", "mechanism_of", "problem_of", "singularity_distance", "wrap_joint"]
