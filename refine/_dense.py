"""Dense output: linear interpolation between knots, projected onto closure by vectorised
Newton steps, with intervals split until no angle changes by more than `max_step`."""

from __future__ import annotations

import numpy as np

import planner

SAFETY = 0.9


def densify(lengths: np.ndarray, knots: np.ndarray, max_step: float, rounds: int = 6) -> np.ndarray:
    """Dense samples `(K, n)` through `knots (N, n)`; the knots themselves are kept.

    Raises ValueError if the projected samples still step more than `max_step` after
    `rounds` refinements (the knots are not on one smooth sheet).
    """
    path = knots
    for _ in range(rounds):
        steps = np.abs(np.diff(path, axis=0)).max(axis=1)
        parts = np.maximum(np.ceil(steps / (SAFETY * max_step)).astype(int), 1)
        if np.all(parts == 1):
            return path
        owner = np.repeat(np.arange(parts.size), parts)
        first = np.cumsum(parts) - parts
        frac = (np.arange(owner.size) - first[owner]) / parts[owner]
        rows = path[owner] + frac[:, None] * (path[owner + 1] - path[owner])
        moved = frac > 0
        rows[moved] = planner.project_closure(lengths, rows[moved])
        path = np.vstack([rows, path[-1:]])
    steps = np.abs(np.diff(path, axis=0)).max()
    if steps > max_step:
        raise ValueError(f"dense samples still step {steps:.3g} rad after projection")
    return path
