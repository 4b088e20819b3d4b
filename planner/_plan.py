"""`plan()`: input checks, the decision (topology), the strategies, assembly and a self-check."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ._fast import fast_pieces
from ._geometry import closure_residual, project_closure, wrap
from ._paper import paper_pieces
from ._pieces import Piece
from ._sampling import assemble, sample_segment
from ._topology import Topology, classify, component_sign
from ._torus import torus_segment
from ._validate import (
    CLOSURE_TOL,
    as_configuration,
    as_lengths,
    check_closes,
    check_max_step,
    check_same_base,
    check_strategy,
)
from .errors import ConstructionError, LengthsError

#: Every sample between the given endpoints closes to this relative residual (the contract).
PATH_CLOSURE_TOL = 1e-9


@dataclass(frozen=True)
class Move:
    """One move of a path: `kind`, its inclusive sample range `start..end` (consecutive moves
    share the junction sample, where the path may have a kink) and the links it concerns."""

    kind: str
    start: int
    end: int
    links: tuple[int, ...]


@dataclass(frozen=True)
class PlanResult:
    """Answer of `plan()`.

    exists: whether start and goal are connected.
    path: `(K, n)` link angles (unwrapped, base included), `path[0]` is the start as given and
        `path[-1]` the goal modulo 2 pi; None when no path exists.
    moves: the moves that make the path, in order.
    reason: why no path exists (the certificate), else None.
    topology: the C-space topology of the lengths.
    strategy: the strategy used ("fast", "paper"; "torus" and "degenerate" need none).
    stats: samples, segments, moves, seconds.
    """

    exists: bool
    path: np.ndarray | None
    moves: tuple[Move, ...]
    reason: str | None
    topology: Topology
    strategy: str
    stats: dict = field(default_factory=dict)


def _degenerate_pieces(lengths, start, goal, max_step) -> list[Piece]:
    """C-space is one straight configuration: start and goal are it, within tolerance."""
    delta = wrap(goal - start)
    count = max(2, int(np.ceil(np.abs(delta).max() / (0.9 * max_step))) + 1)
    t = np.linspace(0.0, 1.0, count)[:, None]
    return [Piece(start[None, :] + t * delta[None, :], "degenerate", tuple(range(lengths.size)))]


def _self_check(lengths, path, max_step, topo, start, closure_tol) -> None:
    """Refuse to return a path that breaks the contract (raises ConstructionError)."""
    inner = path[1:-1]
    if inner.size:
        res = closure_residual(lengths, inner).max()
        if not res <= closure_tol:
            raise ConstructionError(f"internal check: a sample has closure residual {res:.3e}")
    step = np.abs(np.diff(path, axis=0)).max() if path.shape[0] > 1 else 0.0
    if not step <= max_step * (1 + 1e-9):
        raise ConstructionError(f"internal check: a step of {step:.4g} rad exceeds max_step")
    if np.abs(path[:, 0] - start[0]).max() > 1e-9:
        raise ConstructionError("internal check: the base moved")
    if topo.kind == "two_components":
        comp = component_sign(lengths, topo.long_links, path)
        if np.any(comp != comp[0]):
            raise ConstructionError("internal check: the component changed")


def plan(lengths, start, goal, max_step: float = 0.05, strategy: str = "fast") -> PlanResult:
    """Decide whether `start` and `goal` are connected and, if so, return a path between them.

    lengths: `(n,)` positive link lengths in loop order, link 0 the base.
    start, goal: `(n,)` absolute link angles that close (residual at most 1e-6) and share
        the base angle.
    max_step: largest change of any angle between consecutive samples, in [1e-4, 1] rad.
    strategy: "fast" (few segments, each moving many diagonals) or "paper" (one accordion-
        move per link, as in the paper). Both are complete.

    Raises a `PlannerError` (a `ValueError`) naming the argument for bad input.
    """
    began = time.perf_counter()
    L = as_lengths(lengths)
    n = L.size
    topo = classify(L)
    if topo.kind == "empty":
        raise LengthsError(f"`lengths` admit no configuration: {topo.note}")
    S = as_configuration(start, n, "start")
    G = as_configuration(goal, n, "goal")
    check_closes(L, S, "start")
    check_closes(L, G, "goal")
    check_same_base(S, G)
    max_step = check_max_step(max_step)
    strategy = check_strategy(strategy)

    closure_tol = PATH_CLOSURE_TOL
    if topo.kind == "degenerate":
        used = "degenerate"
        closure_tol = CLOSURE_TOL
        pieces = _degenerate_pieces(L, S, G, max_step)
    elif topo.kind == "two_components":
        used = "torus"
        c_s = int(component_sign(L, topo.long_links, S))
        c_g = int(component_sign(L, topo.long_links, G))
        if c_s != c_g:
            a, b, c = topo.long_links
            reason = (
                f"start and goal lie in different components: links {a}, {b}, {c} are long "
                f"(L2 + L3 exceeds half the total by {topo.margin:.3g}), and the sign of "
                f"cross(u_{a}, u_{b}) is {c_s:+d} at start but {c_g:+d} at goal; it cannot "
                "change along any motion (Kapovich-Millson)"
            )
            return PlanResult(False, None, (), reason, topo, used,
                              {"seconds": time.perf_counter() - began, "samples": 0, "segments": 0})
        Sp, Gp = project_closure(L, S), project_closure(L, G)
        seg = torus_segment(L, L, np.arange(n), np.zeros(n), topo.long_links, Sp, Gp, float(S[0]))
        pieces = [Piece(sample_segment(seg, max_step), "torus", tuple(range(n)))]
    else:
        used = strategy
        Sp, Gp = project_closure(L, S), project_closure(L, G)
        if strategy == "fast":
            pieces = fast_pieces(L, Sp, Gp, max_step)
        else:
            pieces = paper_pieces(L, Sp, Gp, max_step)
    path, ranges = assemble(S, G, [p.samples for p in pieces])
    _self_check(L, path, max_step, topo, S, closure_tol)
    moves = tuple(Move(p.kind, first, last, p.links) for p, (first, last) in zip(pieces, ranges))
    stats = {
        "seconds": time.perf_counter() - began,
        "samples": int(path.shape[0]),
        "segments": len(pieces),
    }
    return PlanResult(True, path, moves, None, topo, used, stats)
