"""Planning among obstacles (obstacles.md sections 3 and 4): the obstacle-free complete plan when
it is clear, else a certificate that no path exists (start and goal in different components, or
a winding number about an obstacle that differs), else a search in reachable-distance space.

The answer says which guarantee it has: `exists` True with a certified path; False only with a
certificate; None when the search found nothing, with what it searched (`searched`).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from planner import clock
from planner.contract import DEFAULT_MAX_STEP, DEFAULT_STRATEGY
from planner.errors import OptionError
from planner.loop.complete import PlanResult, plan
from planner.loop.linkage import Linkage
from planner.loop.moves import Move, MoveKind
from planner.loop.sampling import Sampling

from ._grid import DEFAULT_RESOLUTION, GridAnswer, finer_resolution, grid_nodes, grid_resolution, grid_search
from ._rrt import RrtAnswer, rrt_connect
from .clearance import Clearance, CollisionError, check_clearance
from .model import ObstacleError, Obstacles, link_clearance, winding_numbers

__all__ = ["DEFAULT_SEARCH_SECONDS", "certified", "check_ends", "plan_among"]

#: How long the search may take by default (seconds).
DEFAULT_SEARCH_SECONDS = 10.0
#: Chains the grid searches first get this long of RRT-Connect, which finds the easy paths
#: sooner (a path it finds is as certified; the grid runs when it finds none).
FIRST_TRY_SECONDS = 0.05
#: The largest n - 3 searched on a grid (resolution complete); longer chains by RRT-Connect.
GRID_DIMENSIONS = max(DEFAULT_RESOLUTION)
#: A finer grid is searched only when its estimated time (the last grid's seconds per node times
#: its nodes, times this) fits in what is left of `search_seconds`.
REFINE_SAFETY = 1.5


def check_ends(linkage: Linkage, obstacles: Obstacles, ends: dict[str, np.ndarray]) -> None:
    """An `ObstacleError` naming the field, the link, the obstacle and the distance when the base
    link or a configuration of `ends` (name -> `(n,)`) is within the margin of an obstacle."""
    if not len(obstacles):
        return
    names = list(ends)
    dist, which = link_clearance(linkage, np.stack([ends[k] for k in names]), obstacles)
    short = dist < obstacles.margin if obstacles.margin > 0 else dist <= 0
    if short[:, 0].any():
        o = obstacles.items[int(which[0, 0])]
        raise ObstacleError(f"the base (link 0) is within {dist[0, 0]:.6g} of obstacle {o.name!r}, less than the margin "
                            f"{obstacles.margin:g} (clearance + link width): it never moves, so no motion keeps clear")
    for row, field in enumerate(names):
        if short[row].any():
            link = int(np.argmin(dist[row]))
            o = obstacles.items[int(which[row, link])]
            raise ObstacleError(f"the {field} collides: link {link} is within {dist[row, link]:.6g} of obstacle {o.name!r}, "
                                f"less than the margin {obstacles.margin:g} (clearance + link width)", field)


def certified(result: PlanResult, linkage: Linkage, obstacles: Obstacles, max_step: float,
              max_samples: int | None) -> PlanResult:
    """`result` (a PlanResult with a path) with its certified clearance, its path holding the
    samples the check added (the moves' sample ranges follow them)."""
    cleared = check_clearance(linkage, result.path, obstacles, max_step, max_samples=max_samples)
    kept = cleared.kept
    return _with(result, cleared, tuple(Move(m.kind, int(kept[m.start]), int(kept[m.end]), m.links) for m in result.moves))


def _with(result: PlanResult, cleared: Clearance, moves: tuple[Move, ...]) -> PlanResult:
    """`result` with the certified path of `cleared`, its clearance and its `moves`."""
    stats = dict(result.stats, samples=int(cleared.path.shape[0]), clearance_samples_added=cleared.added)
    return replace(result, path=cleared.path, moves=moves, clearance=cleared, stats=stats)


def _tree_searched(tree: RrtAnswer) -> dict:
    return {"method": "rrt_connect", "seconds": tree.seconds, "samples": tree.samples, "resolution": None,
            "cell": None, "nodes": tree.nodes, "guarantee": "none"}


def _positive(seconds: object) -> float:
    try:
        value = float(seconds)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise OptionError(f"`search_seconds` must be a number, got {seconds!r}", "search_seconds") from None
    if not (value > 0 and np.isfinite(value)):
        raise OptionError(f"`search_seconds` is {value:g}: it must be finite and > 0", "search_seconds")
    return value


def plan_among(lengths: object, start: object, goal: object, obstacles: object, max_step: float = DEFAULT_MAX_STEP,
               strategy: str = DEFAULT_STRATEGY, max_samples: int | None = None, *, clearance: float = 0.0,
               link_width: float = 0.0, search_seconds: float = DEFAULT_SEARCH_SECONDS,
               resolution: int | None = None) -> PlanResult:
    """The plan of `start` to `goal` among `obstacles` (an `Obstacles`, or a list as
    `Obstacles.of` takes with `clearance` and `link_width`), as `planner.plan` documents it: the
    single loop's complete plan (`planner.loop.plan`) when it is certified clear, else a
    certificate, else a search of at most `search_seconds`."""
    linkage = Linkage(lengths).require_closable()
    obs = Obstacles.of(obstacles, clearance, link_width)  # type: ignore[arg-type]
    if resolution is not None:
        grid_resolution(linkage.n - 3, resolution)
    search_seconds = _positive(search_seconds)
    free = plan(linkage, start, goal, max_step, strategy, max_samples)
    S, G = linkage.configuration(start, "start"), linkage.configuration(goal, "goal")
    return _from_free(free, linkage, S, G, obs, float(max_step), max_samples, search_seconds, resolution)


def _grid_searches(linkage: Linkage, start: np.ndarray, goal: np.ndarray, obstacles: Obstacles, sampling: Sampling,
                   resolution: int | None, deadline: float) -> tuple[GridAnswer, list[GridAnswer]]:
    """The grid search at `resolution` and, when it was not given (the default) and the grid is
    exhausted without a path, at finer grids (`finer_resolution`) while each fits before the
    `deadline`: the last answer and every one searched, coarsest first."""
    k = linkage.n - 3
    answers = [grid_search(linkage, start, goal, obstacles, sampling, resolution, deadline)]
    while resolution is None and answers[-1].cleared is None and answers[-1].exhausted:
        last = answers[-1]
        finer = finer_resolution(k, last.resolution)
        if finer is None:
            break
        estimate = REFINE_SAFETY * last.seconds * grid_nodes(k, finer) / grid_nodes(k, last.resolution)
        if clock.now() + estimate > deadline:
            break
        answers.append(grid_search(linkage, start, goal, obstacles, sampling, finer, deadline))
    return answers[-1], answers


def _grid_why(grids: list[GridAnswer]) -> str:
    """What the grid searches `grids` (coarsest first, none with a path) found."""
    exhausted = [g for g in grids if g.exhausted]
    if not exhausted:
        return "the grid search ran out of time"
    finest = exhausted[-1]
    why = f"no path through a grid of {finest.resolution} cells per free diagonal (each at most {finest.cell:.3g} wide)"
    if len(exhausted) > 1:
        why += " nor the coarser " + ", ".join(str(g.resolution) for g in exhausted[:-1])
    if not grids[-1].exhausted:
        why += f"; the grid of {grids[-1].resolution} ran out of time"
    return why


def _from_free(result: PlanResult, linkage: Linkage, start: np.ndarray, goal: np.ndarray, obstacles: Obstacles,
               max_step: float, max_samples: int | None, search_seconds: float, resolution: int | None) -> PlanResult:
    """The plan among `obstacles`, from the obstacle-free `result` of `start` to `goal` `(n,)`;
    see the module's docstring."""
    began = time.perf_counter()
    check_ends(linkage, obstacles, {"start": start, "goal": goal})
    if not result.exists:
        return replace(result, certificate={"kind": "component"})
    try:
        return certified(result, linkage, obstacles, max_step, max_samples)
    except CollisionError as exc:
        contact = exc
    w_s, w_g = winding_numbers(linkage, np.stack([start, goal]), obstacles)
    differ = np.flatnonzero(w_s != w_g)
    if differ.size:
        j = int(differ[0])
        name = obstacles.items[j].name
        reason = (f"the joint polygon winds {int(w_s[j])} times about obstacle {name!r} at start and {int(w_g[j])} times "
                  "at goal; a motion that never touches the obstacle cannot change that number")
        cert = {"kind": "winding", "obstacle": name, "start": int(w_s[j]), "goal": int(w_g[j])}
        return replace(result, exists=False, path=None, moves=(), reason=reason, certificate=cert,
                       stats=dict(result.stats, samples=0, seconds=time.perf_counter() - began + result.stats["seconds"]))
    k = linkage.n - 3
    deadline = began + search_seconds
    sampling = Sampling(max_step, max_samples)
    cleared: Clearance | None = None
    if k <= GRID_DIMENSIONS:  # RRT-Connect finds the easy paths sooner; the grid is resolution complete
        tree = rrt_connect(linkage, start, goal, obstacles, sampling, min(deadline, time.perf_counter() + FIRST_TRY_SECONDS))
        cleared, method, searched = tree.cleared, "rrt_connect", _tree_searched(tree)
        if cleared is None:
            grid, grids = _grid_searches(linkage, start, goal, obstacles, sampling, resolution, deadline)
            cleared, method = grid.cleared, "grid"
            # a path: the grid that found it; none: the finest grid exhausted
            finest = grid if cleared is not None else next((g for g in reversed(grids) if g.exhausted), grid)
            searched = {"method": method, "seconds": sum(g.seconds for g in grids) + tree.seconds,
                        "samples": sum(g.samples for g in grids) + tree.samples,
                        "resolution": finest.resolution, "cell": finest.cell,
                        "guarantee": "resolution" if finest.exhausted else "none"}
            why = _grid_why(grids)
    else:
        tree = rrt_connect(linkage, start, goal, obstacles, sampling, deadline)
        cleared, method, searched = tree.cleared, "rrt_connect", _tree_searched(tree)
        why = f"RRT-Connect found none in {tree.seconds:.3g} s ({tree.nodes} nodes)"
    if cleared is not None:
        kind = MoveKind.GRID if method == "grid" else MoveKind.RRT
        found = replace(result, searched=searched, stats=dict(result.stats, segments=1,
                                                              seconds=result.stats["seconds"] + time.perf_counter() - began))
        return _with(found, cleared, (Move(kind, 0, cleared.path.shape[0] - 1, tuple(range(linkage.n))),))
    reason = f"the obstacle-free path collides ({contact}); no certificate applies and {why}"
    return replace(result, exists=None, path=None, moves=(), reason=reason, searched=searched,
                   stats=dict(result.stats, samples=0, seconds=result.stats["seconds"] + time.perf_counter() - began))
