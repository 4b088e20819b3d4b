"""`planner.plan`: the single loop's complete plan (`planner.loop.plan`), or the plan among
obstacles (`planner.obstacles.plan_among`) when obstacles are given."""

from __future__ import annotations

from planner.contract import DEFAULT_MAX_STEP, DEFAULT_STRATEGY
from planner.loop import PlanResult
from planner.loop import plan as plan_loop
from planner.obstacles import DEFAULT_SEARCH_SECONDS, plan_among

__all__ = ["plan"]


def plan(lengths: object, start: object, goal: object, max_step: float = DEFAULT_MAX_STEP,
         strategy: str = DEFAULT_STRATEGY, max_samples: int | None = None, *, obstacles: object = None,
         clearance: float = 0.0, link_width: float = 0.0, search_seconds: float = DEFAULT_SEARCH_SECONDS,
         resolution: int | None = None) -> PlanResult:
    """Decide whether `start` and `goal` are connected and, if so, return a path between them:
    `lengths`, `start`, `goal`, `max_step`, `strategy` and `max_samples` as `planner.loop.plan`
    takes them.

    obstacles: points, discs and convex polygons in the planner's frame (an `Obstacles`, or a
        list as `Obstacles.of` takes with `clearance` and `link_width`). Then the answer is the
        obstacle-free plan if it is certified clear; else a certificate that no path exists
        (`certificate`); else a search in reachable-distance space for at most `search_seconds`
        (chains of up to seven links: RRT-Connect for 0.05 s, then a grid of `resolution`
        cells per free diagonal, resolution complete; longer chains: RRT-Connect), `exists`
        None when it finds nothing. Every path returned among obstacles has passed
        `check_clearance` (`clearance`).

    Raises what `planner.loop.plan` raises, and an `ObstacleError` when the base, the start or
    the goal is within the margin of an obstacle.
    """
    if obstacles is None:
        return plan_loop(lengths, start, goal, max_step, strategy, max_samples)
    return plan_among(lengths, start, goal, obstacles, max_step, strategy, max_samples, clearance=clearance,
                      link_width=link_width, search_seconds=search_seconds, resolution=resolution)
