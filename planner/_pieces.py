"""A sampled piece of a path, and the kinds of move that make pieces (one list of names)."""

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
    DRIVEN = "driven"  #: a goal by driven joints: the continuation from the start (`planner.mechanism`)


@dataclass(frozen=True)
class Piece:
    """Samples `(K, n)` of one move (`kind`), with the links it concerns."""

    samples: np.ndarray
    kind: MoveKind
    links: tuple[int, ...]
