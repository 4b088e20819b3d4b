"""Dense output: samples at equal steps of the knots' chords (their largest angle change, summed
along the path), linear between knots and projected onto closure by vectorised Newton steps;
an interval whose step still exceeds `max_step` is split and its new samples projected. The same
splitting makes a user's path (closed to the input tolerance) into one that meets the path
contract (`closed_path`), for the answers that return it."""

from __future__ import annotations

import numpy as np

import planner

from ._paths import largest_steps

#: Samples are spaced to this fraction of `max_step`: projection bends the chords a little.
SAFETY = 0.95


def densify(lengths: np.ndarray, knots: np.ndarray, max_step: float, rounds: int = 6) -> np.ndarray:
    """Dense samples `(K, n)` through `knots (N, n)` (exactly closed, unwrapped), from the
    first knot to the last, every angle step at most `max_step`.

    The samples are placed at equal steps (`SAFETY * max_step`) of the chords' cumulative
    largest angle change, so their number is about the path's length in that norm over the
    step, with no rounding per knot interval (keeping every knot cost up to 1.7 times that on
    six-bars). Raises ValueError if the projected samples still step more than `max_step`
    after `rounds` refinements (the knots are not on one smooth sheet).
    """
    chord = largest_steps(knots)
    at = np.concatenate([[0.0], np.cumsum(chord)])
    count = max(1, int(np.ceil(at[-1] / (SAFETY * max_step))))
    s = at[-1] * (np.arange(count + 1) / count)
    i = np.minimum(np.searchsorted(at, s, side="right") - 1, knots.shape[0] - 2)
    frac = np.clip((s - at[i]) / np.where(chord[i] > 0, chord[i], 1.0), 0.0, 1.0)  # a resting chord: its start
    path = knots[i] + frac[:, None] * (knots[i + 1] - knots[i])
    path[0], path[-1] = knots[0], knots[-1]
    path[1:-1] = planner.project_closure(lengths, path[1:-1])
    return split_long_steps(lengths, path, max_step, rounds)


def split_long_steps(lengths: np.ndarray, path: np.ndarray, max_step: float, rounds: int = 6) -> np.ndarray:
    """`path (K, n)` (closed between its ends) with every step longer than `max_step` split
    into equal parts whose new samples are projected onto closure: `(K', n)`, K' >= K. Raises
    ValueError if steps still exceed `max_step` after `rounds` splits."""
    for _ in range(rounds):
        steps = largest_steps(path)
        if steps.max(initial=0.0) <= max_step:
            return path
        parts = np.where(steps > max_step, np.ceil(steps / (SAFETY * max_step)), 1).astype(int)
        owner = np.repeat(np.arange(parts.size), parts)
        first = np.cumsum(parts) - parts
        frac = (np.arange(owner.size) - first[owner]) / parts[owner]
        rows = path[owner] + frac[:, None] * (path[owner + 1] - path[owner])
        moved = frac > 0
        rows[moved] = planner.project_closure(lengths, rows[moved])
        path = np.vstack([rows, path[-1:]])
    steps = largest_steps(path).max(initial=0.0)
    if steps > max_step:
        raise ValueError(f"dense samples still step {steps:.3g} rad after projection")
    return path


def closed_path(lengths: np.ndarray, path: np.ndarray, max_step: float) -> np.ndarray:
    """`path (K, n)`, a valid input path (closed to `planner.INPUT_CLOSURE_TOL`), meeting the path
    contract: its interior samples that do not close to `planner.PATH_CLOSURE_TOL` projected
    onto closure, then its steps past `max_step` split (`split_long_steps`). A path that meets
    the contract already is returned as it is. `(K', n)`."""
    out = path.copy()
    inner = out[1:-1]
    loose = planner.closure_residual(lengths, inner) > planner.PATH_CLOSURE_TOL
    if loose.any():
        inner[loose] = planner.project_closure(lengths, inner[loose])
    return split_long_steps(lengths, out, max_step)
