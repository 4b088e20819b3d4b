"""The contract's numbers, stated once (`../shared/design/api.md`, "Conventions"): tolerances,
the allowed range and default of `max_step`, the strategies. The planner, the refiner and the
service all read them from here; `planner.check_path` applies them to a whole path.
"""

from __future__ import annotations

__all__ = [
    "ANGLE_TOL",
    "DEAD_POINT_RTOL",
    "DEFAULT_MAX_STEP",
    "DEFAULT_STRATEGY",
    "INPUT_CLOSURE_TOL",
    "MAX_STEP_RANGE",
    "MIN_LINK_RATIO",
    "PATH_CLOSURE_TOL",
    "STEP_RTOL",
    "STRATEGIES",
]

#: A configuration given as input (start, goal, a user's path) is accepted when its relative
#: closure residual `|sum_i l_i u_i| / sum_i l_i` is at most this.
INPUT_CLOSURE_TOL = 1e-6
#: Every sample strictly between a returned path's ends closes to this relative residual.
PATH_CLOSURE_TOL = 1e-9
#: Radians: start and goal share the base angle, the base stays put along a path, and a path's
#: ends equal start and goal (modulo 2 pi), each to this.
ANGLE_TOL = 1e-9
#: Relative slack on `max_step` when a path's steps are checked (rounding of the samples).
STEP_RTOL = 1e-9
#: Relative to the sum of the lengths: a plan that fails to build or fails its own check is
#: refused as a `LengthsError` naming its shortest link when that link is shorter than this (its
#: triangles are thinner than the chart's diagonals can be placed in floating point: its angle
#: turns by up to pi while a diagonal moves by twice its length); with every link longer, such a
#: failure is a defect (500). Nothing is refused up front: most chains with shorter links plan
#: correctly (the three-long family at 100,000 links has 6-36 % of them, tests/test_odd_lengths.py).
MIN_LINK_RATIO = 1e-6
#: Relative to an input's range: every dead point of a linkage is enclosed in an interval of the
#: input this wide, certified to hold exactly one simple root (linkages.md section 3).
DEAD_POINT_RTOL = 1e-9
#: Largest change of any angle between consecutive samples (radians): default and range.
DEFAULT_MAX_STEP = 0.05
MAX_STEP_RANGE = (1e-4, 1.0)
#: The planner's strategies; both are complete.
STRATEGIES = ("fast", "paper")
DEFAULT_STRATEGY = "fast"
