"""Obstacles (obstacles.md): the model, the certified check, the certificates and the searches.

`Obstacles` are points, discs and convex polygons with a clearance and a link width (`model`);
`check_clearance` certifies a path clear of them between samples too (`clearance`);
`plan_among` plans among them: the single loop's complete plan when it is clear, else a
certificate that no path exists (components, or `winding_numbers` that differ), else a
resolution-complete grid or RRT-Connect in reachable-distance space (`search`).
"""

from .clearance import Clearance, CollisionError, check_clearance, half_travel
from .model import Obstacle, ObstacleError, Obstacles, closest_points, link_clearance, winding_numbers
from .search import DEFAULT_SEARCH_SECONDS, certified, check_ends, plan_among

__all__ = ["DEFAULT_SEARCH_SECONDS", "Clearance", "CollisionError", "Obstacle", "ObstacleError", "Obstacles", "certified",
           "check_clearance", "check_ends", "closest_points", "half_travel", "link_clearance", "plan_among",
           "winding_numbers"]
