"""nbar refine: smoothing of planner paths under loop closure (CasADi/Ipopt), dense exact
sampling, timing (TOPP-RA) and quality metrics.

`refine(lengths, path)` returns a `RefineResult` whose path keeps every guarantee of a planner
path (`planner.check_path`); `plan_and_refine(lengths, start, goal)` plans first.
`RefineOptions` holds every default and range (`RANGES`); `arc_parameter`, `unit_duration` and
`joint_angles` (the planner's, re-exported) are the path helpers the exports share.
"""

from planner import joint_angles

from ._options import MARGINS, RANGES, SOLVERS, Limits, RefineOptions
from ._paths import arc_parameter
from ._refine import RefineResult, Status, plan_and_refine, refine
from ._structured import set_step_bytes
from ._timing import unit_duration
from ._transcription import set_cache_size
from .errors import PathError, RefineError, RefineOptionError

__all__ = [
    "MARGINS",
    "RANGES",
    "SOLVERS",
    "Limits",
    "PathError",
    "RefineError",
    "RefineOptionError",
    "RefineOptions",
    "RefineResult",
    "Status",
    "arc_parameter",
    "joint_angles",
    "plan_and_refine",
    "refine",
    "set_cache_size",
    "set_step_bytes",
    "unit_duration",
]
