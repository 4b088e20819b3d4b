"""nbar refine: smoothing of planner paths under loop closure (CasADi/Ipopt), dense exact
sampling, timing (TOPP-RA) and quality metrics.

`refine(lengths, path)` returns a `RefineResult` whose path keeps every guarantee of a planner
path (`planner.check_path`); `plan_and_refine(lengths, start, goal)` plans first.
`RefineOptions` holds every default and range (`RANGES`); `arc_parameter`, `arc_length`,
`unit_duration` and `joint_angles` (the planner's, re-exported) are the path helpers the exports
share. The steps `refine` is made of are public for benchmarks and scripts: `closed_path` (a
path's dense exact samples), `denser` and `time_optimal` (TOPP-RA under velocity, acceleration
and torque limits), `torque_of_joints` (the actuated joints' torques along joint angles).
`refine_linkage` refines a linkage's plan (`planner.linkages`): `smooth_inputs` (two or more
inputs: the shipped transcription), `natural_smooth` (its natural-coordinate reference) and
`time_linkage` (TOPP-RA on a path in its own length) are its steps.
"""

from planner import joint_angles

from ._dense import closed_path
from ._linkage import LinkageRefineResult, refine_linkage, time_linkage
from ._linkage_natural import natural_smooth
from ._linkage_smooth import smooth_inputs
from ._options import MARGINS, RANGES, SOLVERS, Limits, RefineOptions
from ._paths import arc_length, arc_parameter
from ._refine import RefineResult, Status, plan_and_refine, refine, torque_of_joints
from ._structured import set_step_bytes
from ._timing import denser, time_optimal, unit_duration
from ._transcription import set_cache_size
from .errors import PathError, RefineError, RefineOptionError

__all__ = [
    "MARGINS",
    "RANGES",
    "SOLVERS",
    "Limits",
    "LinkageRefineResult",
    "PathError",
    "RefineError",
    "RefineOptionError",
    "RefineOptions",
    "RefineResult",
    "Status",
    "arc_length",
    "arc_parameter",
    "closed_path",
    "denser",
    "joint_angles",
    "natural_smooth",
    "plan_and_refine",
    "refine",
    "refine_linkage",
    "set_cache_size",
    "set_step_bytes",
    "smooth_inputs",
    "time_linkage",
    "time_optimal",
    "torque_of_joints",
    "unit_duration",
]
