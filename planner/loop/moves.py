"""A sampled route (rows and the moves that made them) and the kinds of move (one list of names)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np


class MoveKind(StrEnum):
    """What made a piece of a path (`Move.kind`; equal to its string value)."""

    ACCORDION = "accordion"  #: the paper's accordion-move: one pair of units brought to its goal and fused
    SPECIAL_ACCORDION = "special_accordion"  #: the paper's special accordion-move (a frozen sign flipped first)
    MULTI_ACCORDION = "multi_accordion"  #: the fast strategy: one straight segment flipping many triangles
    FOUR_BAR = "four_bar"  #: the paper's four-bar move
    TORUS = "torus"  #: the three-long-link move: a geodesic of the torus of short links
    DEGENERATE = "degenerate"  #: C-space is one straight configuration
    GRID = "grid"  #: the search among obstacles: straight lines and flips between nodes of a grid in D
    RRT = "rrt"  #: the search among obstacles: RRT-Connect over certified straight lines in reachable-distance space
    DRIVEN = "driven"  #: a goal by driven joints: the continuation from the start (`planner.mechanism`)


@dataclass(frozen=True)
class Move:
    """One move of a path: `kind`, its inclusive sample range `start..end` (consecutive moves
    share the junction sample, where the path may have a kink) and the links it concerns."""

    kind: MoveKind
    start: int
    end: int
    links: tuple[int, ...]


@dataclass(frozen=True)
class Piece:
    """Samples `(K, n)` of one move (`kind`), with the links it concerns."""

    samples: np.ndarray
    kind: MoveKind
    links: tuple[int, ...]


@dataclass(frozen=True)
class Route:
    """A strategy's answer before assembly: `rows (K, n)` and the `moves` that made them."""

    rows: np.ndarray
    moves: tuple[Move, ...]

    @classmethod
    def of_pieces(cls, pieces: list[Piece]) -> Route:
        """Consecutive pieces joined (each piece's first sample is the previous one's last)."""
        moves, first = [], 0
        for p in pieces:
            last = first + p.samples.shape[0] - 1
            moves.append(Move(p.kind, first, last, p.links))
            first = last
        rows = pieces[0].samples if len(pieces) == 1 else np.concatenate(
            [pieces[0].samples] + [p.samples[1:] for p in pieces[1:]], axis=0)
        return cls(rows, tuple(moves))
