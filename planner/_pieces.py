"""A sampled piece of a path: its samples and what kind of move made it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Piece:
    """Samples `(K, n)` of one move (`kind`), with the links it concerns."""

    samples: np.ndarray
    kind: str
    links: tuple[int, ...]
