"""The paper's complete planner for single loops of revolute joints.

`Linkage(lengths)` is the validated chain (topology, closure, components, projection, joint
positions, the path contract `check_path`); `topology(lengths)` and `component(lengths, theta)`
give its Kapovich-Millson structure; `plan(lengths, start, goal)` decides whether start and goal
are connected and builds the exact path of accordion-moves, a four-bar move or the torus move
(`PlanResult`, its `Move`s). The modules the other rooms build on are public: `chart`
(reachable-distance coordinates), `flips` (sign flips as legs), `sampling` (the path contract's
samples), `geometry` (closure and angles), `moves`, `topology`, `validate`; `local` is the
paper's local method, the baseline the complete planner is measured against.
"""

from .complete import Certified, PlanResult, plan
from .geometry import closure_residual, joint_angles, project_closure, wrap
from .linkage import Linkage, check_path, component
from .moves import Move, MoveKind
from .topology import KINDS, Topology, topology

__all__ = ["KINDS", "Certified", "Linkage", "Move", "MoveKind", "PlanResult", "Topology", "check_path", "closure_residual", "component",
           "joint_angles", "plan", "project_closure", "topology", "wrap"]
