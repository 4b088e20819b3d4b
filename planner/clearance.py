"""The certified clearance of a path among obstacles (obstacles.md section 2): not only at the
samples but along the whole motion between them.

Between samples `q, q'`, along any closed motion in which each angle moves monotonically from
`q_j` to `q'_j`, every point of link `i` travels at most
`D_i = min(sum_{j<=i} l_j |dtheta_j|, sum_{j>=i} l_j |dtheta_j|)` (its position is a sum of link
vectors from the fixed base either way round the loop), so at every moment it is within
`D_i / 2` of where it is at `q` or at `q'`. A step is certified clear when each moving link's
clearance at both samples, less `D_i / 2`, is at least 0. A step that is not, although its
samples are clear, is split at its midpoint (projected onto closure) and tested again, down to
`max_step / 2**MAX_HALVINGS`; one still uncertain then is a collision. A link clear of an
obstacle keeps at least the margin (clearance + link width) from it, and never touches it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._geometry import closure_residual, project_closure
from .contract import DEFAULT_MAX_STEP, PATH_CLOSURE_TOL
from .errors import PathError, WorkLimitError
from .linkage import Linkage
from .obstacles import ObstacleError, Obstacles, link_clearance

__all__ = ["MAX_HALVINGS", "Clearance", "CollisionError", "check_clearance", "is_clear"]

#: Halvings of a step before an uncertain step counts as a collision (obstacles.md: max_step / 64).
MAX_HALVINGS = 6
#: Paths of at most this many angles are measured exactly everywhere (no cap; a six-bar's plan
#: checked in about 0.8 ms instead of 2.8 ms).
EXACT_UP_TO = 1 << 14


class CollisionError(PathError):
    """A path meets an obstacle (within the margin) at a sample, or between samples where
    splitting cannot certify it clear: `sample` (the sample, or the step's first sample),
    `link`, `obstacle` (its name) and `distance` (the link's distance less the margin, < 0 at a
    sample)."""

    def __init__(self, message: str, field: str | None = None, sample: int = -1, link: int = -1,
                 obstacle: str = "", distance: float = float("nan")) -> None:
        super().__init__(message, field)
        self.sample, self.link, self.obstacle, self.distance = sample, link, obstacle, distance

    def __reduce__(self):
        return (type(self), (str(self), self.field, self.sample, self.link, self.obstacle, self.distance))


@dataclass(frozen=True)
class Clearance:
    """A path's certified clearance.

    min: the least clearance, less the margin, that any moving link keeps from any obstacle
        along the whole motion, between samples too (>= 0; `inf` without obstacles).
    sample: the step (from sample `sample` to `sample + 1` of `path`) where it is least.
    link, obstacle: the link and the obstacle's name there.
    path: `(K', n)` the path with the samples the check added to certify it (`K' >= K`).
    added: how many samples it added.
    kept: `(K,)` the row of `path` where each sample of the input path sits.
    """

    min: float
    sample: int
    link: int
    obstacle: str
    path: np.ndarray
    added: int
    kept: np.ndarray


def _half_travel(lengths: np.ndarray, path: np.ndarray) -> np.ndarray:
    """`(K-1, n-1)`: `D_i / 2` of each moving link over each step of `path (K, n)`."""
    moved = np.abs(np.diff(path, axis=0)) * lengths  # (K-1, n): l_j |dtheta_j|
    forward = np.cumsum(moved, axis=1)
    backward = np.cumsum(moved[:, ::-1], axis=1)[:, ::-1]
    return 0.5 * np.minimum(forward, backward)[:, 1:]


def _step_bounds(clear: np.ndarray, half: np.ndarray) -> np.ndarray:
    """`(K-1, n-1)`: each moving link's certified clearance over each step, from its clearance
    `clear (K, n-1)` at the samples, less `half = D_i / 2` `(K-1, n-1)`."""
    return np.minimum(clear[:-1], clear[1:]) - half


def is_clear(values: np.ndarray, margin: float) -> np.ndarray:
    """Where clearances less the margin `values` are clear: at least 0, and more than 0 when the
    margin is 0 (a link that touches an obstacle collides with it)."""
    return np.asarray(values >= 0 if margin > 0 else values > 0)


def _collision(obstacles: Obstacles, clear: np.ndarray, which: np.ndarray, position: np.ndarray, rows: np.ndarray,
               why: str) -> CollisionError:
    """The error for the least clearance among `rows` of the (split) path, whose rows lie at
    `position` along the input's samples (the error names the input's sample before it)."""
    k, i = np.unravel_index(int(np.argmin(clear[rows])), clear[rows].shape)
    row, link = int(rows[k]), int(i) + 1
    name = obstacles.items[int(which[row, link])].name
    value, at = float(clear[row, i]), float(position[row])
    where = f"sample {int(at)}" if at == int(at) else f"{at - int(at):.3g} of the way from sample {int(at)} to {int(at) + 1}"
    return CollisionError(f"{why}: link {link} comes within {value + obstacles.margin:.6g} of obstacle {name!r} at {where} "
                          f"(the margin is {obstacles.margin:g})", "path", int(at), link, name, value)


def check_clearance(lengths: object, path: object, obstacles: object, max_step: float = DEFAULT_MAX_STEP, *,
                    clearance: float = 0.0, link_width: float = 0.0, max_samples: int | None = None) -> Clearance:
    """Certify that `path (K, n)` keeps every moving link clear of every obstacle, between
    samples too (obstacles.md section 2), splitting steps where the samples alone cannot tell.

    lengths: `(n,)` link lengths (or a `Linkage`); path: a motion that meets the path contract
        (`check_path` with `max_step`).
    obstacles: an `Obstacles` (with its own clearance and link width), or a list as
        `Obstacles.of` takes, with `clearance` and `link_width`.
    max_samples: a bound on the certified path's samples (a `WorkLimitError` past it).

    Raises `ObstacleError` when the base link is within the margin of an obstacle, and
    `CollisionError` (a `PathError`) when a sample, or a step still uncertain at
    `max_step / 2**MAX_HALVINGS`, is; else returns the `Clearance`.
    """
    linkage = Linkage(lengths).require_closable()
    if isinstance(obstacles, Obstacles):
        if clearance or link_width:
            raise ObstacleError("give `clearance` and `link_width` to `Obstacles.of`, not also here")
        obs = obstacles
    else:
        obs = Obstacles.of(obstacles, clearance, link_width)  # type: ignore[arg-type]
    arr = linkage.check_path(path, max_step)
    given = arr.shape[0]
    if not len(obs):
        return Clearance(float("inf"), 0, 1, "", arr, 0, np.arange(given))
    L = linkage.lengths
    # distances are needed exactly only below `cap`: a link at least that far from every
    # obstacle at both ends of a step is certified clear over it whatever the exact value
    # (small paths are measured exactly at once: the cap's two passes would cost more)
    half = _half_travel(L, arr)
    cap = obs.margin + 2.0 * float(half.max(initial=0.0)) + 1e-9 * linkage.total
    if arr.size <= EXACT_UP_TO:
        cap = np.inf
    dist, which = link_clearance(linkage, arr, obs, cap)
    if dist[0, 0] < obs.margin:
        name = obs.items[int(which[0, 0])].name
        raise ObstacleError(f"the base (link 0) is within {dist[0, 0]:.6g} of obstacle {name!r}, less than the margin "
                            f"{obs.margin:g} (clearance + link width): it never moves, so no motion keeps clear")
    clear = dist[:, 1:] - obs.margin
    position = np.arange(given, dtype=float)  # each row's place along the input's samples
    if not is_clear(clear, obs.margin).all():
        raise _collision(obs, clear, which, position, np.flatnonzero(~is_clear(clear, obs.margin).all(axis=1))[:1],
                         "the path collides")
    for halving in range(MAX_HALVINGS + 1):
        bounds = _step_bounds(clear, half)
        uncertain = np.flatnonzero(~is_clear(bounds, obs.margin).all(axis=1))
        if not uncertain.size:
            break
        if halving == MAX_HALVINGS:
            first = int(position[uncertain[0]])
            raise _collision(obs, clear, which, position, np.union1d(uncertain, uncertain + 1),
                             f"the path cannot be certified clear between samples {first} and {first + 1} (split down "
                             f"to max_step / {2 ** MAX_HALVINGS})")
        if max_samples is not None and arr.shape[0] + uncertain.size > max_samples:
            raise WorkLimitError(f"certifying the clearance needs more than max_samples = {max_samples} samples",
                                 limit=max_samples, estimate=arr.shape[0] + uncertain.size)
        mids = project_closure(L, 0.5 * (arr[uncertain] + arr[uncertain + 1]))
        if not closure_residual(L, mids).max() <= PATH_CLOSURE_TOL:
            raise PathError(f"the path's step from sample {int(position[uncertain[0]])} is too long to split on the loop closure")
        mid_dist, mid_which = link_clearance(linkage, mids, obs, cap)
        at = uncertain + 1
        arr = np.insert(arr, at, mids, axis=0)
        half = _half_travel(L, arr)
        position = np.insert(position, at, 0.5 * (position[uncertain] + position[uncertain + 1]))
        dist, which = np.insert(dist, at, mid_dist, axis=0), np.insert(which, at, mid_which, axis=0)
        clear = dist[:, 1:] - obs.margin
        hit = ~is_clear(mid_dist[:, 1:] - obs.margin, obs.margin).all(axis=1)
        if hit.any():
            rows = at + np.arange(at.size)  # where the midpoints now sit
            raise _collision(obs, clear, which, position, rows[hit][:1], "the path collides between samples")
    # the least bound from exact distances: a capped distance only bounds it from below, so
    # every row where a capped bound could be lower than the least exact one is measured exactly
    measured = np.zeros(arr.shape[0], dtype=bool)  # rows measured without the cap
    for _ in range(2):
        bounds = _step_bounds(clear, half)
        capped = (dist[:, 1:] >= cap) & ~measured[:, None]
        loose = capped[:-1] | capped[1:]
        exact_least = float(bounds[~loose].min(initial=np.inf))
        steps = np.flatnonzero((loose & (bounds < exact_least)).any(axis=1))
        if not steps.size:
            break
        if not np.isfinite(exact_least):  # nothing measured exactly yet: the least step's two rows first
            steps = steps[[int(np.argmin(bounds[steps].min(axis=1)))]]
        rows = np.union1d(steps, steps + 1)
        dist[rows], which[rows] = link_clearance(linkage, arr[rows], obs)
        measured[rows] = True
        clear = dist[:, 1:] - obs.margin
    bounds = _step_bounds(clear, half)
    k, i = np.unravel_index(int(np.argmin(bounds)), bounds.shape)
    nearer = k if clear[k, i] <= clear[k + 1, i] else k + 1
    return Clearance(float(bounds[k, i]), int(k), int(i) + 1, obs.items[int(which[nearer, i + 1])].name, arr,
                     arr.shape[0] - given, np.flatnonzero(position == np.floor(position)))
