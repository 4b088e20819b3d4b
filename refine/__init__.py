"""nbar refine: smoothing of planner paths under loop closure (CasADi/Ipopt), dense exact
sampling, timing (TOPP-RA) and quality metrics.

`refine(lengths, path)` returns a `RefineResult` whose path keeps every guarantee of a planner
path; `plan_and_refine(lengths, start, goal)` plans first.
"""

from ._options import Limits, RefineOptions
from ._paths import joint_angles
from ._refine import RefineResult, Status, plan_and_refine, refine
from .errors import PathError, RefineError, RefineOptionError

__all__ = [
    "Limits",
    "PathError",
    "RefineError",
    "RefineOptionError",
    "RefineOptions",
    "RefineResult",
    "Status",
    "joint_angles",
    "plan_and_refine",
    "refine",
]
