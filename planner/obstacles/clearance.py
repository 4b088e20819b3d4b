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

import threading
from dataclasses import dataclass

import numpy as np

from planner._blocks import BLOCK, for_blocks
from planner.contract import DEFAULT_MAX_STEP, PATH_CLOSURE_TOL
from planner.core import kernels
from planner.errors import PathError, WorkLimitError
from planner.loop.geometry import closure_residual, projected_onto_closure
from planner.loop.linkage import Linkage

from .model import ObstacleError, Obstacles, link_clearance

__all__ = ["MAX_HALVINGS", "Clearance", "CollisionError", "check_clearance", "half_travel", "is_clear"]

#: Halvings of a step before an uncertain step counts as a collision (obstacles.md: max_step / 64).
MAX_HALVINGS = 6
#: Paths of at most this many angles are measured exactly everywhere, without bounding them
#: first (a six-bar's plan among one obstacle checked in about 1.1 ms instead of 2.3 ms).
EXACT_UP_TO = 1 << 14
#: About this many path entries per block of steps certified together (the distances inside
#: a block go in `_blocks.BLOCK`-sized pieces of their own).
STEPS_BLOCK = 1 << 19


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


def half_travel(moved: np.ndarray) -> np.ndarray:
    """`(..., n-1)`: the travel bound `D_i / 2` of each moving link over a step whose angles
    move by `moved (..., n) = l_j |dtheta_j|` (the rule of the module's docstring; the last
    axis runs along the links)."""
    forward = np.cumsum(moved, axis=-1)
    backward = np.cumsum(moved[..., ::-1], axis=-1)[..., ::-1]
    return 0.5 * np.minimum(forward, backward)[..., 1:]


def _half_travel(lengths: np.ndarray, before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """`(R, n-1)`: `D_i / 2` of each moving link over the steps from `before (R, n)` to
    `after (R, n)` (`path[:-1]` and `path[1:]` for a path's steps), in the compiled core
    (`half_travel` without it)."""
    core = kernels()
    if core is None:
        return half_travel(np.abs(after - before) * lengths)
    out = np.empty((before.shape[0], before.shape[1] - 1))
    lengths = np.ascontiguousarray(lengths, dtype=float)
    for_blocks(before.shape[0], before.shape[1],
               lambda lo, hi: core.half_travel(before[lo:hi], after[lo:hi], lengths, out[lo:hi]))
    return out


def _caps(margin: float, need: np.ndarray, slack: float) -> np.ndarray:
    """`(R, n)`: the distance below which each link's is needed exactly at rows whose steps
    either side have `D_i / 2` at most `need (R, n-1)`: above `margin + need` (by `slack`) a link
    is certified clear on both steps by a lower bound alone; the base (link 0) needs only its margin."""
    return np.concatenate([np.full((need.shape[0], 1), margin), margin + need + slack], axis=1)


def _step_bounds(clear: np.ndarray, half: np.ndarray) -> np.ndarray:
    """`(K-1, n-1)`: each moving link's certified clearance over each step, from its clearance
    `clear (K, n-1)` at the samples, less `half = D_i / 2` `(K-1, n-1)`."""
    return np.minimum(clear[:-1], clear[1:]) - half


def is_clear(values: np.ndarray, margin: float) -> np.ndarray:
    """Where clearances less the margin `values` are clear: at least 0, and more than 0 when the
    margin is 0 (a link that touches an obstacle collides with it)."""
    return np.asarray(values >= 0 if margin > 0 else values > 0)


def _ints(values: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.int64)


def loose_sides(dist: np.ndarray, capped_at: np.ndarray, half: np.ndarray, a: np.ndarray, b: np.ndarray,
                active: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """`(m,)` bools for steps `j` from row `a[j]` to row `b[j]` of `dist`, `capped_at (R, n)` with
    travel bounds `half[active[j]]` (of `half (S, n-1)`): whether some link of row `a[j]`
    (before), or of row `b[j]` (after), is not clear over the step while its distance is only a
    lower bound (at or above its cap). The compiled core's `loose_sides`; the numpy twin is
    `loose_sides_reference`."""
    core = kernels()
    if core is None:
        return loose_sides_reference(dist, capped_at, half, a, b, active, margin)
    before, after = np.empty(a.shape[0], dtype=np.uint8), np.empty(a.shape[0], dtype=np.uint8)
    core.loose_sides(np.ascontiguousarray(dist), np.ascontiguousarray(capped_at), np.ascontiguousarray(half), _ints(a),
                     _ints(b), _ints(active), margin, not margin > 0, before, after)
    return before.view(bool), after.view(bool)


def loose_sides_reference(dist: np.ndarray, capped_at: np.ndarray, half: np.ndarray, a: np.ndarray, b: np.ndarray,
                          active: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """`loose_sides` in numpy (the compiled core's twin)."""
    da, db, h = dist[a, 1:], dist[b, 1:], half[active]
    before = (~is_clear(da - margin - h, margin) & (da >= capped_at[a, 1:])).any(axis=1)
    after = (~is_clear(db - margin - h, margin) & (db >= capped_at[b, 1:])).any(axis=1)
    return before, after


def uncertain_steps(dist: np.ndarray, half: np.ndarray, a: np.ndarray, b: np.ndarray, active: np.ndarray,
                    margin: float) -> np.ndarray:
    """`(m,)` bools, for the steps of `loose_sides`: whether some link is not certified clear over
    the step (the lesser of its distances at the two rows, less the margin and its travel bound).
    The compiled core's `uncertain_steps`; the numpy twin is `uncertain_steps_reference`."""
    core = kernels()
    if core is None:
        return uncertain_steps_reference(dist, half, a, b, active, margin)
    out = np.empty(a.shape[0], dtype=np.uint8)
    core.uncertain_steps(np.ascontiguousarray(dist), np.ascontiguousarray(half), _ints(a), _ints(b), _ints(active),
                         margin, not margin > 0, out)
    return out.view(bool)


def uncertain_steps_reference(dist: np.ndarray, half: np.ndarray, a: np.ndarray, b: np.ndarray, active: np.ndarray,
                              margin: float) -> np.ndarray:
    """`uncertain_steps` in numpy (the compiled core's twin)."""
    return np.asarray(~is_clear(np.minimum(dist[a, 1:], dist[b, 1:]) - margin - half[active], margin).all(axis=1))


def step_summary(dist: np.ndarray, capped_at: np.ndarray, half: np.ndarray,
                 margin: float) -> tuple[float, np.ndarray, np.ndarray]:
    """Over the steps between consecutive rows of `dist`, `capped_at (K, n)` with travel bounds
    `half (K-1, n-1)`: each moving link's certified bound is `_step_bounds`', loose where the
    nearer side's distance is only a lower bound. Returns the least bound that is not loose, the
    steps with a loose bound, and the least loose bound of each of them. The compiled core's
    `step_summary`; the numpy twin is `step_summary_reference`."""
    core = kernels()
    if core is None:
        return step_summary_reference(dist, capped_at, half, margin)
    loose, least = np.empty(dist.shape[0] - 1, dtype=np.uint8), np.empty(dist.shape[0] - 1)
    exact_least = core.step_summary(np.ascontiguousarray(dist), np.ascontiguousarray(capped_at), np.ascontiguousarray(half),
                                    margin, loose, least)
    steps = np.flatnonzero(loose)
    return exact_least, steps, least[steps]


def step_summary_reference(dist: np.ndarray, capped_at: np.ndarray, half: np.ndarray,
                           margin: float) -> tuple[float, np.ndarray, np.ndarray]:
    """`step_summary` in numpy (the compiled core's twin)."""
    clear, inexact = dist[:, 1:] - margin, dist[:, 1:] >= capped_at[:, 1:]
    bounds = _step_bounds(clear, half)
    loose = (inexact[:-1] & (clear[:-1] <= clear[1:])) | (inexact[1:] & (clear[1:] <= clear[:-1]))
    exact_least = float(bounds[~loose].min(initial=np.inf))
    steps = np.flatnonzero(loose.any(axis=1))
    return exact_least, steps, np.where(loose[steps], bounds[steps], np.inf).min(axis=1)


def least_bound(dist: np.ndarray, half: np.ndarray, margin: float) -> tuple[float, int, int]:
    """The least of `_step_bounds` over the steps between consecutive rows of `dist (K, n)` with
    travel bounds `half (K-1, n-1)`, and where: `(value, step, moving link from 0)`, the first
    in row order. The compiled core's `least_bound`; the numpy twin is `least_bound_reference`."""
    core = kernels()
    if core is None:
        return least_bound_reference(dist, half, margin)
    value, k, i = core.least_bound(np.ascontiguousarray(dist), np.ascontiguousarray(half), margin)
    return float(value), int(k), int(i)


def least_bound_reference(dist: np.ndarray, half: np.ndarray, margin: float) -> tuple[float, int, int]:
    """`least_bound` in numpy (the compiled core's twin)."""
    bounds = _step_bounds(dist[:, 1:] - margin, half)
    k, i = np.unravel_index(int(np.argmin(bounds)), bounds.shape)
    return float(bounds[k, i]), int(k), int(i)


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
    `max_step / 2**MAX_HALVINGS`, is; else returns the `Clearance`. Steps are independent, so
    they are certified in blocks (on several threads when large); the error names a contact in
    the first block that has one, not always the first contact along the path (splitting may
    meet one before an earlier step is decided).
    """
    linkage = Linkage(lengths).require_closable()
    if isinstance(obstacles, Obstacles):
        if clearance or link_width:
            raise ObstacleError("give `clearance` and `link_width` to `Obstacles.of`, not also here")
        obs = obstacles
    else:
        obs = Obstacles.of(obstacles, clearance, link_width)  # type: ignore[arg-type]
    arr = linkage.check_path(path, max_step)
    given, n = arr.shape
    if not len(obs):
        return Clearance(float("inf"), 0, 1, "", arr, 0, np.arange(given))
    budget = _Budget(max_samples, given)
    blocks: dict[int, _Steps] = {}

    def certify(lo: int, hi: int) -> None:
        blocks[lo] = _Steps(linkage, arr[lo:hi + 1], obs, lo, arr.size <= EXACT_UP_TO, budget)

    for_blocks(given - 1, max(1, n * BLOCK // STEPS_BLOCK), certify)
    parts = [blocks[lo] for lo in sorted(blocks)]
    if not parts[0].exact:
        _make_least_exact(parts)
    out = np.concatenate([b.path[:-1] for b in parts] + [arr[-1:]])
    starts = np.cumsum([0] + [b.path.shape[0] - 1 for b in parts])
    least = [b.least() for b in parts]
    at = min(range(len(parts)), key=lambda j: least[j][0])
    value, step, link, name = least[at]
    kept = np.concatenate([start + b.kept()[:-1] for start, b in zip(starts, parts, strict=False)] + [[out.shape[0] - 1]])
    return Clearance(value, int(starts[at] + step), link, name, out, out.shape[0] - given, kept)


def _make_least_exact(parts: list[_Steps]) -> None:
    """Measure what makes the least bound over all `parts` exact: a bound that comes from a
    lower bound of a distance (loose) could be less than the least exact one `E`, so every
    loose step below `E` is measured again, exactly below `E` more than its cap. (With nothing
    exact yet, the least loose step first, exactly.) After that every loose bound is at least
    `E`, so the least bound is exact."""
    loose = [b.loose() for b in parts]
    least = min(exact_least for exact_least, _, _ in loose)
    if not np.isfinite(least):
        j = min(range(len(parts)), key=lambda j: float(loose[j][2].min(initial=np.inf)))
        steps = loose[j][1][[int(np.argmin(loose[j][2]))]]
        parts[j].measure(np.union1d(steps, steps + 1), np.inf)
        loose[j] = parts[j].loose()
        least = loose[j][0]  # the only part with an exact bound
    for b, (_, steps, bounds) in zip(parts, loose, strict=True):
        below = steps[bounds < least]
        if below.size:
            b.measure(np.union1d(below, below + 1), least)


class _Budget:
    """The samples a check's path may grow to (`limit`, None: no bound), shared by its blocks' threads."""

    def __init__(self, limit: int | None, samples: int) -> None:
        self.limit, self.samples, self._lock = limit, samples, threading.Lock()

    def take(self, count: int) -> None:
        """Add `count` samples, or raise a `WorkLimitError` when the path would pass the limit."""
        if self.limit is None:
            return
        with self._lock:
            self.samples += count
            if self.samples > self.limit:
                raise WorkLimitError(f"certifying the clearance needs more than max_samples = {self.limit} samples",
                                     limit=self.limit, estimate=self.samples)


def _measure_exactly(linkage: Linkage, obs: Obstacles, rows: np.ndarray, path: np.ndarray, dist: np.ndarray,
                     which: np.ndarray, capped_at: np.ndarray) -> None:
    """Measure `rows` of `path` exactly, in place in `dist`, `which` and `capped_at` (inf: exact)."""
    caps = np.full((rows.size, path.shape[1]), np.inf)
    dist[rows], which[rows] = link_clearance(linkage, path[rows], obs, caps)
    capped_at[rows] = caps


class _Growing:
    """Arrays that share their first axis, grown at its end by doubling their capacity (a block's
    rows while its steps are split, or its steps): `arrays` the filled part, `count` rows."""

    def __init__(self, *arrays: np.ndarray) -> None:
        self.count, self._arrays = arrays[0].shape[0], list(arrays)

    @property
    def arrays(self) -> list[np.ndarray]:
        """The arrays' filled rows (views)."""
        return [a[:self.count] for a in self._arrays]

    def append(self, *values: np.ndarray) -> np.ndarray:
        """Append rows, one value per array, and return their indices."""
        added = values[0].shape[0]
        if self.count + added > self._arrays[0].shape[0]:
            size = max(2 * self._arrays[0].shape[0], self.count + added)
            grown = []
            for arr in self._arrays:
                bigger = np.empty((size,) + arr.shape[1:], dtype=arr.dtype)
                bigger[:self.count] = arr[:self.count]
                grown.append(bigger)
            self._arrays = grown
        for arr, value in zip(self._arrays, values, strict=True):
            arr[self.count:self.count + added] = value
        self.count += added
        return np.arange(self.count - added, self.count)


class _Steps:
    """A block of a path's steps, certified when built: samples `offset .. offset + k - 1` of
    the path, `arr (k, n)` (the `CollisionError`s name those), split where uncertain.

    path: `(k', n)` the block with its added samples; position: `(k',)` each row's place along
        the input's samples; half: `(k'-1, n-1)` each step's `D_i / 2`; dist, which: `(k', n)`
        the links' distances and nearest obstacles; capped_at: `(k', n)` what each row was
        measured against (a distance at or above it is a lower bound, below it exact).
    exact: measure every distance exactly (small paths: bounding them first would cost more).
    """

    def __init__(self, linkage: Linkage, arr: np.ndarray, obs: Obstacles, offset: int, exact: bool,
                 budget: _Budget) -> None:
        self.linkage, self.obs, self.exact = linkage, obs, exact
        self.slack = 1e-9 * linkage.total
        self.path, self.position = arr, offset + np.arange(arr.shape[0], dtype=float)
        self.half = _half_travel(linkage.lengths, arr[:-1], arr[1:])
        self.dist = np.zeros(arr.shape)
        self.which = np.zeros(arr.shape, dtype=int)
        self.capped_at = np.zeros(arr.shape)
        self.measure(np.arange(arr.shape[0]), 0.0)
        if offset == 0 and self.dist[0, 0] < obs.margin:  # the base never moves: its first sample tells
            name = obs.items[int(self.which[0, 0])].name
            raise ObstacleError(f"the base (link 0) is within {self.dist[0, 0]:.6g} of obstacle {name!r}, less than the "
                                f"margin {obs.margin:g} (clearance + link width): it never moves, so no motion keeps clear")
        clear = self.clear
        held = is_clear(clear, obs.margin)
        if not held.all():
            raise _collision(obs, clear, self.which, self.position, np.flatnonzero(~held.all(axis=1))[:1], "the path collides")
        self._split(budget)

    @property
    def clear(self) -> np.ndarray:
        """`(k', n-1)`: the moving links' distances less the margin."""
        return self.dist[:, 1:] - self.obs.margin

    def measure(self, rows: np.ndarray, above: float) -> None:
        """Measure `rows` again: exactly where a link's distance is below what certifies both
        steps beside it plus `above` (inf: everywhere)."""
        if self.exact or np.isinf(above):
            _measure_exactly(self.linkage, self.obs, rows, self.path, self.dist, self.which, self.capped_at)
            return
        need = np.zeros((rows.size, self.path.shape[1] - 1))
        inner = rows < self.half.shape[0]
        need[inner] = self.half[rows[inner]]
        after = rows > 0
        need[after] = np.maximum(need[after], self.half[rows[after] - 1])
        caps = _caps(self.obs.margin, need + above, self.slack)
        self.dist[rows], self.which[rows] = link_clearance(self.linkage, self.path[rows], self.obs, caps)
        self.capped_at[rows] = caps

    def _split(self, budget: _Budget) -> None:
        """Split the uncertain steps until each is certified (or a collision is raised). Only the
        steps still uncertain are worked on: the midpoints are appended as rows, each step knows
        its two rows, and the block is put back in order along the path once at the end."""
        L, obs, margin = self.linkage.lengths, self.obs, self.obs.margin
        k = self.path.shape[0]
        rows = _Growing(self.path, self.position, self.dist, self.which, self.capped_at)
        steps = _Growing(np.arange(k - 1), np.arange(1, k), self.half)  # each step's rows and D_i / 2
        active = np.arange(k - 1)
        for halving in range(MAX_HALVINGS + 1):
            path, position, dist, which, capped_at = rows.arrays
            left, right, half = steps.arrays
            a, b = left[active], right[active]
            if not self.exact:
                before, after = loose_sides(dist, capped_at, half, a, b, active, margin)
                loose = np.union1d(a[before], b[after])
                if loose.size:  # a lower bound too low for a step (its cap was set for longer steps): measure
                    _measure_exactly(self.linkage, obs, loose, path, dist, which, capped_at)
            uncertain = np.flatnonzero(uncertain_steps(dist, half, a, b, active, margin))
            if not uncertain.size:
                break
            a, b, split = a[uncertain], b[uncertain], active[uncertain]
            first = int(position[a].min())
            if halving == MAX_HALVINGS:
                at = int(np.argmin(position[a]))
                raise _collision(obs, dist[:, 1:] - margin, which, position, np.array([a[at], b[at]]),
                                 f"the path cannot be certified clear between samples {first} and {first + 1} (split "
                                 f"down to max_step / {2 ** MAX_HALVINGS})")
            budget.take(uncertain.size)
            mids, closed = projected_onto_closure(L, 0.5 * (path[a] + path[b]))
            if not closure_residual(L, mids[~closed]).max(initial=0.0) <= PATH_CLOSURE_TOL:
                raise PathError(f"the path's step from sample {first} is too long to split on the loop closure")
            first_half, second_half = _half_travel(L, path[a], mids), _half_travel(L, mids, path[b])
            caps = (np.full(mids.shape, np.inf) if self.exact else
                    _caps(margin, np.maximum(first_half, second_half), self.slack))
            mid_dist, mid_which = link_clearance(self.linkage, mids, obs, caps)
            new = rows.append(mids, 0.5 * (position[a] + position[b]), mid_dist, mid_which, caps)
            hit = ~is_clear(mid_dist[:, 1:] - margin, margin).all(axis=1)
            if hit.any():
                path, position, dist, which, _ = rows.arrays
                raise _collision(obs, dist[:, 1:] - margin, which, position, new[hit][:1],
                                 "the path collides between samples")
            half[split], right[split] = first_half, new  # step (a, b) becomes (a, mid) and (mid, b)
            active = np.concatenate([split, steps.append(new, b, second_half)])
        if rows.count > k:
            path, position, dist, which, capped_at = rows.arrays
            left, _, half = steps.arrays
            order = np.argsort(position, kind="stable")
            rank = np.empty_like(order)
            rank[order] = np.arange(order.size)
            self.half = np.empty_like(half)
            self.half[rank[left]] = half
            self.path, self.position = path[order], position[order]
            self.dist, self.which, self.capped_at = dist[order], which[order], capped_at[order]

    def loose(self) -> tuple[float, np.ndarray, np.ndarray]:
        """The least exact bound over these steps, and the steps whose least bound comes from a
        lower bound of a distance (the nearer side inexact), with those bounds."""
        return step_summary(self.dist, self.capped_at, self.half, self.obs.margin)

    def least(self) -> tuple[float, int, int, str]:
        """The least bound: its value, step, link and obstacle."""
        value, k, i = least_bound(self.dist, self.half, self.obs.margin)
        margin = self.obs.margin
        nearer = k if self.dist[k, i + 1] - margin <= self.dist[k + 1, i + 1] - margin else k + 1
        return value, k, i + 1, self.obs.items[int(self.which[nearer, i + 1])].name

    def kept(self) -> np.ndarray:
        """Where the block's own samples sit in `path`."""
        return np.flatnonzero(self.position == np.floor(self.position))
