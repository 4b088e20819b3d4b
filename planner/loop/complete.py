"""The single loop's complete plan (`planner.loop.plan`): input checks, the decision (topology),
the strategies, assembly and a self-check. Obstacles are the obstacles room's
(`planner.obstacles.plan_among`); `planner.plan` chooses between the two."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from planner.contract import DEFAULT_MAX_STEP, DEFAULT_STRATEGY, INPUT_CLOSURE_TOL, MIN_LINK_RATIO, PATH_CLOSURE_TOL
from planner.errors import ConstructionError, LengthsError, PathError

from ._fast import fast_route
from ._paper import paper_pieces
from ._torus import sample_torus
from .chart import Chart
from .geometry import project_closure, wrap
from .linkage import Linkage
from .moves import Move, MoveKind, Route
from .sampling import SAFETY, Sampling, assemble, fewest_samples
from .topology import TOPOLOGY_RTOL, Topology
from .validate import check_max_step, check_same_base, check_strategy


class Certified(Protocol):
    """What a plan among obstacles carries as its `clearance` (`planner.obstacles.Clearance`):
    the certified least distance `min`, and the sample, link and obstacle where it is least."""

    @property
    def min(self) -> float: ...
    @property
    def sample(self) -> int: ...
    @property
    def link(self) -> int: ...
    @property
    def obstacle(self) -> str: ...


@dataclass(frozen=True)
class PlanResult:
    """Answer of `plan()`.

    exists: whether start and goal are connected: True with a path, False with a certificate;
        among obstacles also None, when the search found no path and no certificate applies.
    path: `(K, n)` link angles (unwrapped, base included), `path[0]` is the start as given and
        `path[-1]` the goal modulo 2 pi; None when no path exists (or none was found).
    moves: the moves that make the path, in order (their kinds say when the topology chose the
        move: "torus" with three long links, "degenerate" for a straight-only C-space).
    reason: why no path exists (the certificate), else None.
    topology: the C-space topology of the lengths.
    strategy: the strategy asked for ("fast" or "paper").
    certificate: among obstacles, when `exists` is False: `{"kind": "component"}` or
        `{"kind": "winding", "obstacle", "start", "goal"}` (the two winding numbers); else None.
    clearance: among obstacles, the path's certified `Clearance` (between samples too).
    searched: among obstacles, when the search ran: `seconds`, `samples` (configurations
        checked), `resolution` (grid cells per free diagonal), `cell` (the widest cell, in the
        lengths' units) and `guarantee` ("resolution": the grid holds no path; "none").
    stats: `samples`; `samples_min`, the fewest samples any sampling of these moves could have
        (each move's length in the largest-angle norm over `max_step`, see `fewest_samples`);
        `segments`; `seconds`.
    """

    exists: bool | None
    path: np.ndarray | None
    moves: tuple[Move, ...]
    reason: str | None
    topology: Topology
    strategy: str
    stats: dict = field(default_factory=dict)
    certificate: dict | None = None
    clearance: Certified | None = None
    searched: dict | None = None


def _degenerate_route(n: int, start: np.ndarray, goal: np.ndarray, sampling: Sampling) -> Route:
    """C-space is one straight configuration: start and goal are it, within tolerance."""
    delta = wrap(goal - start)
    count = max(2, int(np.ceil(np.abs(delta).max() / (SAFETY * sampling.max_step))) + 1)
    sampling.charge(count)
    t = np.linspace(0.0, 1.0, count)[:, None]
    return Route(start[None, :] + t * delta[None, :], (Move(MoveKind.DEGENERATE, 0, count - 1, tuple(range(n))),))


def _no_path_reason(linkage: Linkage, c_s: int, c_g: int) -> str:
    topo = linkage.topology
    a, b, c = topo.long_links
    return (
        f"start and goal lie in different components: links {a}, {b}, {c} are long "
        f"(L2 + L3 exceeds half the total by {topo.margin:.3g}), and the sign of "
        f"cross(u_{a}, u_{b}) is {c_s:+d} at start but {c_g:+d} at goal; it cannot "
        "change along any motion (Kapovich-Millson)"
    )


def _band_error(topo: Topology, strategy: str, why: str) -> LengthsError:
    """The 422 for lengths inside the non-manifold band (within `TOPOLOGY_RTOL` of L2 + L3 = 1/2,
    counted as the boundary, connected) where no route was built: `why`, and the margin."""
    side = "above" if topo.margin > 0 else "below"
    return LengthsError(
        f"L2 + L3 is {abs(topo.margin):.3g} of the total {side} 1/2, inside the band of {TOPOLOGY_RTOL:g} where lengths "
        f"count as the boundary (connected, not a manifold); {why} (strategy {strategy!r}); move the lengths further "
        f"than {TOPOLOGY_RTOL:g} from it, to either side", "lengths")


def _build(linkage: Linkage, L: np.ndarray, S: np.ndarray, G: np.ndarray, strategy: str, sampling: Sampling,
           max_step: float, began: float) -> tuple[np.ndarray, Route] | PlanResult:
    """The checked path `(K, n)` from `S` to `G` and its route, for the unit lengths `L`; or the
    answer that no path exists (start and goal in different components). A `ConstructionError`
    when a move cannot be built or the path fails the contract."""
    n, topo = linkage.n, linkage.topology
    closure_tol = PATH_CLOSURE_TOL
    if topo.kind == "degenerate":
        closure_tol = INPUT_CLOSURE_TOL  # the one configuration is straight: start and goal are it
        route = _degenerate_route(n, S, G, sampling)
    elif topo.component_links:  # two components, or the far side of the non-manifold band
        long_links = topo.component_links
        c_s, c_g = int(linkage.components(S)), int(linkage.components(G))
        if c_s != c_g and topo.kind != "two_components":
            raise _band_error(topo, strategy, f"as given, though, the C-space has two components and start and goal "
                              f"lie in different ones (the cross product of links {long_links[0]} and {long_links[1]} "
                              "has opposite signs): no path joins them unless the lengths are exactly on the boundary")
        if c_s != c_g:
            return PlanResult(False, None, (), _no_path_reason(linkage, c_s, c_g), topo, strategy,
                              {"seconds": time.perf_counter() - began, "samples": 0, "samples_min": 0, "segments": 0})
        Sp, Gp = project_closure(L, np.array([S, G]))
        rows = sample_torus(Chart.of_links(L, np.arange(n), float(S[0])), long_links, Sp, Gp, sampling)
        route = Route(rows, (Move(MoveKind.TORUS, 0, rows.shape[0] - 1, tuple(range(n))),))
    else:
        Sp, Gp = project_closure(L, np.array([S, G]))
        try:
            route = fast_route(L, Sp, Gp, sampling) if strategy == "fast" else Route.of_pieces(paper_pieces(L, Sp, Gp, sampling))
        except ConstructionError as exc:
            if topo.kind != "non_manifold":
                raise
            raise _band_error(topo, strategy, str(exc)) from None
    path = assemble(S, G, route.rows)
    try:
        linkage.check_path(path, max_step, start=S, goal=G, closure_tol=closure_tol)
    except PathError as exc:
        raise ConstructionError(f"internal check: {exc}") from None
    return path, route


def _too_thin(linkage: Linkage, exc: ConstructionError) -> LengthsError | None:
    """What refuses a plan that failed to build or failed its own check: a link shorter than
    `MIN_LINK_RATIO` of the sum of the lengths, whose triangles and diagonals are thinner than
    floating point can place (the error names the shortest), or None when every link is longer
    (then the failure is a defect)."""
    L = linkage.lengths
    shortest = int(np.argmin(L))
    ratio = float(L[shortest] / linkage.total)
    if ratio >= MIN_LINK_RATIO:
        return None
    return LengthsError(f"`lengths[{shortest}]` is {L[shortest]:.3g}, {ratio:.3g} of the sum of the lengths: the plan of "
                        f"these lengths failed its own check ({exc}), since that link's triangles are thinner than "
                        f"floating point can place; lengthen it to at least {MIN_LINK_RATIO:g} of the sum, or merge it "
                        "into a neighbour", "lengths")


def plan(lengths: object, start: object, goal: object, max_step: float = DEFAULT_MAX_STEP,
         strategy: str = DEFAULT_STRATEGY, max_samples: int | None = None) -> PlanResult:
    """Decide whether `start` and `goal` are connected and, if so, return a path between them.

    lengths: `(n,)` positive link lengths in loop order, link 0 the base (or a `Linkage`).
    start, goal: `(n,)` absolute link angles that close (residual at most 1e-6) and share
        the base angle.
    max_step: largest change of any angle between consecutive samples, in [1e-4, 1] rad.
    strategy: "fast" (few segments, each moving many diagonals) or "paper" (one accordion-
        move per link, as in the paper). Both are complete.
    max_samples: a bound on the work and the answer's size: past this many samples the
        planner stops with a `WorkLimitError` (None: no bound).

    Raises a `PlannerError` (a `ValueError`) naming the argument for bad input; the returned
    path has passed `check_path` (a `ConstructionError` is raised instead of a path that fails
    it). Obstacles: `planner.plan`.
    """
    began = time.perf_counter()
    linkage = Linkage(lengths).require_closable()
    L = linkage.lengths
    S = linkage.configuration(start, "start")
    G = linkage.configuration(goal, "goal")
    check_same_base(S, G)
    max_step = check_max_step(max_step)
    strategy = check_strategy(strategy)
    sampling = Sampling(max_step, None if max_samples is None else int(max_samples))
    L = L / linkage.total  # the geometry is scale-free: normalised, lengths of 1e-300 or 1e300 work too

    try:
        built = _build(linkage, L, S, G, strategy, sampling, max_step, began)
    except ConstructionError as exc:
        raise _too_thin(linkage, exc) or exc from None
    if isinstance(built, PlanResult):
        return built
    path, route = built
    stats = {
        "seconds": time.perf_counter() - began,
        "samples": int(path.shape[0]),
        "samples_min": fewest_samples(path, [(m.start, m.end) for m in route.moves], max_step),
        "segments": len(route.moves),
    }
    return PlanResult(True, path, route.moves, None, linkage.topology, strategy, stats)
