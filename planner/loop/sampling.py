"""Sampling of smooth segments at about the fewest samples `max_step` allows, and the unwrapping
of a sampled path.

A segment is a map u in [0, 1] -> link angles. A coarse pilot (`PILOT` intervals per segment)
is refined by bisection until each interval is short (at most `SETTLE` target steps) or moves
smoothly (its halves' steps add up to its own, which also exposes an angle that turns by about
a whole turn inside it). That measures how far the fastest angle moves along the segment; the
samples are placed at equal steps of that measure, `SAFETY * max_step` each, and evaluated in
order (the pilot's rows are dropped: they would be extra samples). Last, every step is checked:
an interval whose step still exceeds `max_step` is split into equal parts and only the new
samples are evaluated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType
from typing import Protocol

import numpy as np

from planner._blocks import BLOCK, for_blocks, row_blocks
from planner.cache import bytes_lru
from planner.core import kernels
from planner.errors import ConstructionError, WorkLimitError

from .geometry import TWO_PI, largest_steps, row_max


class Segments(Protocol):
    """evaluate(which (K,), u (K,), out) -> link angles (K, n): segment `which[k]` at `u[k]` in
    [0, 1], on any 2 pi branch (each segment's row must be continuous in u), into `out (K, n)`
    when given."""

    def __call__(self, which: np.ndarray, u: np.ndarray, out: np.ndarray | None = None) -> np.ndarray: ...

#: Samples are spaced to this fraction of `max_step`, leaving room for the estimate.
SAFETY = 0.95
#: Pilot intervals per segment (Chebyshev-spaced: a leg's speed changes fastest near its ends),
#: up to `PILOT_MAX` for narrow rows, where a row costs less than a bisection round's call.
PILOT = 16
PILOT_MAX = 64
#: A pilot interval whose largest step is at most this many target steps is not bisected.
SETTLE = 8
#: Bisection stops where the halves' steps add up to the whole within this (and the halves
#: are at most `SMOOTH_MAX` target steps).
ADDITIVE = 0.05
SMOOTH_MAX = 64
MAX_LEVELS = 40
MAX_ROUNDS = 80
MIN_WIDTH = 1e-15
MAX_PARTS = 64
#: The smallest positive float: a denominator that is never 0.
TINY = float(np.finfo(float).tiny)
#: Blocks of at most this many rows are unwrapped row by row (see `assemble`).
SHORT_BLOCK = 32
#: The rules above as the compiled core's `sample_lines` reads them.
KERNEL_RULES = (SAFETY, float(SETTLE), ADDITIVE, float(SMOOTH_MAX), MAX_LEVELS, MAX_ROUNDS, MIN_WIDTH, MAX_PARTS)


@dataclass
class Sampling:
    """How densely a path is sampled: `max_step` (rad), and at most `max_samples` samples over
    all its segments (None: no limit); `used` counts the samples drawn so far."""

    max_step: float
    max_samples: int | None = None
    used: int = 0

    def charge(self, rows: int) -> None:
        """Count `rows` new samples; raise `WorkLimitError` past `max_samples`."""
        self.used += rows
        if self.max_samples is not None and self.used > self.max_samples:
            raise WorkLimitError(
                f"the path needs more than {self.max_samples} samples at max_step = {self.max_step:g} rad "
                f"(at least {self.used} when the planner stopped): raise `max_step` or ask for fewer links",
                "max_step", self.max_samples, self.used)


class _Rows:
    """Sample rows addressed by id: the first evaluation `(R, n)` (a view of `buffer`, which may
    have room for more rows), then the rows added later in a separate growable array (so a
    refinement never copies the first rows)."""

    def __init__(self, first: np.ndarray, buffer: np.ndarray | None = None) -> None:
        self.first = first
        self.buffer = first if buffer is None else buffer
        self.extra = np.empty((0, first.shape[1]))
        self.count = first.shape[0]

    def add(self, rows: np.ndarray) -> np.ndarray:
        used = self.count - self.first.shape[0]
        need = used + rows.shape[0]
        if need > self.extra.shape[0]:
            grown = np.empty((max(need, 2 * self.extra.shape[0]), self.first.shape[1]))
            grown[:used] = self.extra[:used]
            self.extra = grown
        self.extra[used:need] = rows
        ids = np.arange(self.count, self.count + rows.shape[0])
        self.count += rows.shape[0]
        return ids

    def take(self, ids: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Rows `ids (k,)` -> `(k, n)` (into `out` when given)."""
        out = np.empty((ids.size, self.first.shape[1])) if out is None else out
        later = ids >= self.first.shape[0]
        if not later.any():
            return np.take(self.first, ids, axis=0, out=out)
        out[~later] = self.first[ids[~later]]
        out[later] = self.extra[ids[later] - self.first.shape[0]]
        return out


def _largest_wrapped(d: np.ndarray, out: np.ndarray) -> None:
    """Each row's largest angle change, wrapped to [-pi, pi]: `d (k, n)` (overwritten) -> `out (k,)`."""
    d -= TWO_PI * np.rint(d * (1.0 / TWO_PI))
    np.abs(d, out=d)
    row_max(d, out)


def _steps(store: _Rows, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Largest wrapped angle change from row `left[k]` to row `right[k]`: `(K,)`."""
    out = np.empty(left.size)

    def block(lo: int, hi: int) -> None:
        d = store.take(right[lo:hi])
        d -= store.take(left[lo:hi])
        _largest_wrapped(d, out[lo:hi])

    for_blocks(left.size, store.first.shape[1], block)
    return out


def _row_steps(rows: np.ndarray) -> np.ndarray:
    """Largest wrapped angle change between consecutive rows of `rows (R, n)`: `(R-1,)`."""
    out = np.empty(rows.shape[0] - 1)

    def block(lo: int, hi: int) -> None:
        _largest_wrapped(rows[lo + 1 : hi + 1] - rows[lo:hi], out[lo:hi])

    for_blocks(out.size, rows.shape[1], block)
    return out


class _Intervals:
    """Intervals of segments: segment `seg`, parameters `a_u < b_u`, row ids `a_id`, `b_id` in
    the store and the largest wrapped step `step` between those rows (all `(I,)`); `ordered`
    when they are known to be in order of segment and parameter."""

    def __init__(self, seg: np.ndarray, a_u: np.ndarray, b_u: np.ndarray, a_id: np.ndarray,
                 b_id: np.ndarray, step: np.ndarray, ordered: bool = False) -> None:
        self.seg, self.a_u, self.b_u, self.a_id, self.b_id, self.step = seg, a_u, b_u, a_id, b_id, step
        self.ordered = ordered

    def take(self, mask: np.ndarray) -> _Intervals:
        return _Intervals(self.seg[mask], self.a_u[mask], self.b_u[mask], self.a_id[mask],
                          self.b_id[mask], self.step[mask])

    @staticmethod
    def join(parts: list[_Intervals]) -> _Intervals:
        seg, a_u, b_u, a_id, b_id, step = (np.concatenate([getattr(p, f) for p in parts])
                                           for f in ("seg", "a_u", "b_u", "a_id", "b_id", "step"))
        return _Intervals(seg, a_u, b_u, a_id, b_id, step)

    def split(self, parts: np.ndarray, store: _Rows, evaluate: Segments, sampling: Sampling) -> _Intervals:
        """Each interval cut into `parts (I,)` equal parameter parts; the new inner samples are
        evaluated (and counted) here."""
        owner = np.repeat(np.arange(parts.size), parts)
        first = np.cumsum(parts) - parts
        k = np.arange(owner.size) - first[owner]
        fresh = k > 0  # sub-intervals that start at a new sample
        sampling.charge(int(fresh.sum()))
        width = self.b_u - self.a_u
        sub_a_u = self.a_u[owner] + width[owner] * (k / parts[owner])
        sub_a_id = np.empty(owner.size, dtype=int)
        sub_a_id[~fresh] = self.a_id
        if fresh.any():
            sub_a_id[fresh] = store.add(evaluate(self.seg[owner[fresh]], sub_a_u[fresh]))
        last = first + parts - 1
        sub_b_id = np.empty(owner.size, dtype=int)
        sub_b_id[:-1] = sub_a_id[1:]
        sub_b_id[last] = self.b_id
        sub_b_u = np.empty(owner.size)
        sub_b_u[:-1] = sub_a_u[1:]
        sub_b_u[last] = self.b_u
        step = self.step.copy() if not fresh.any() else _steps(store, sub_a_id, sub_b_id)
        return _Intervals(self.seg[owner], sub_a_u, sub_b_u, sub_a_id, sub_b_id, step)


@bytes_lru(16 << 20)
def _pilot_grid(count: int, per: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`which`, `u` of the pilot's rows and the row ids `inner` that start an interval (read-only)."""
    u = np.tile(0.5 - 0.5 * np.cos(np.linspace(0.0, np.pi, per + 1)), count)  # denser at the ends
    which = np.repeat(np.arange(count), per + 1)
    inner = np.flatnonzero(which[1:] == which[:-1])
    for arr in (u, which, inner):
        arr.setflags(write=False)
    return which, u, inner


def _pilot_size(count: int, width: int) -> int:
    """Pilot intervals per segment for `count` segments of rows `width` wide."""
    return min(max(BLOCK // (8 * count * width), PILOT), PILOT_MAX)


def _pilot(evaluate: Segments, count: int, width: int, sampling: Sampling) -> tuple[_Rows, _Intervals]:
    """The pilot's rows (`PILOT + 1` or more per segment) and its intervals."""
    which, u, inner = _pilot_grid(count, _pilot_size(count, width))
    sampling.charge(u.size)
    store = _Rows(evaluate(which, u))
    return store, _Intervals(which[inner], u[inner], u[inner + 1], inner, inner + 1,
                             _row_steps(store.first)[inner], ordered=True)


def _settle(active: _Intervals, store: _Rows, evaluate: Segments, sampling: Sampling, target: float) -> _Intervals:
    """Bisect the pilot's intervals until each is short or smooth (see the module docstring)."""
    settled: list[_Intervals] = []
    for _ in range(MAX_LEVELS):
        short = active.step <= SETTLE * target
        if not settled and short.all():
            return active  # the pilot is fine enough as it is
        settled.append(active.take(short))
        active = active.take(~short)
        if active.step.size == 0:
            return _Intervals.join(settled)
        if (active.b_u - active.a_u).min() < MIN_WIDTH:
            break
        halves = active.split(np.full(active.step.size, 2), store, evaluate, sampling)
        left, right = halves.step[0::2], halves.step[1::2]
        smooth = (left + right <= (1.0 + ADDITIVE) * active.step) & (np.maximum(left, right) <= SMOOTH_MAX * target)
        both = np.repeat(smooth, 2)
        settled.append(halves.take(both))
        active = halves.take(~both)
    settled.append(active)  # the final check refines what is left
    return _Intervals.join(settled)


def _placement(settled: _Intervals, count: int, target: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Parameters `which (K,)`, `u (K,)` of the samples, in order, junctions once: each segment
    at equal steps (at most `target`) of its settled intervals' cumulative largest step; and
    `bounds (count+1,)`, each segment's first sample and the last one.

    The segments are laid end to end: `x`, the cumulative step over all intervals, maps
    monotonically to `y = segment + u` (a segment's end and the next one's start are the same
    node), interpolated by `_monotone_cubic`.
    """
    seg, a_u, step = settled.seg, settled.a_u, settled.step
    if not settled.ordered:
        order = np.lexsort((a_u, seg))
        seg, a_u, step = seg[order], a_u[order], step[order]
    x = np.empty(seg.size + 1)
    x[0] = 0.0
    np.add.accumulate(step + 1e-12 * target, out=x[1:])  # strictly increasing, even where a segment rests
    y = np.empty(seg.size + 1)
    np.add(seg, a_u, out=y[:-1])
    y[-1] = count
    seg_x = x[np.searchsorted(seg, np.arange(count + 1))]  # where each segment starts (and the last ends)
    total = seg_x[1:] - seg_x[:-1]
    parts = np.maximum(np.ceil(total / target), 1).astype(int)
    owner = np.repeat(np.arange(count), parts)
    last = np.add.accumulate(parts)  # each segment's last sample (sample 0 is the first segment's start)
    k = np.arange(1, owner.size + 1) - (last - parts)[owner]
    which = np.empty(owner.size + 1, dtype=int)
    which[0] = 0
    which[1:] = owner
    u = np.empty(owner.size + 1)
    u[0] = 0.0
    u[1:] = _monotone_cubic(x, y, seg_x[owner] + total[owner] * (k / parts[owner]))
    u[1:] -= owner
    u[last] = 1.0
    np.minimum(u, 1.0, out=u)
    np.maximum(u, 0.0, out=u)
    bounds = np.empty(count + 1, dtype=int)
    bounds[0] = 0
    bounds[1:] = last
    return which, u, bounds


def _monotone_cubic(xs: np.ndarray, ys: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Monotone piecewise-cubic interpolation (Fritsch-Butland slopes) of strictly increasing
    nodes `(xs, ys)` at `x`.

    The speed of a segment varies inside the pilot's intervals; a cubic in the cumulative step
    follows it where linear interpolation would crowd or spread the samples (measured: a
    refinement round in 2 of 3 six-bar plans with linear interpolation).
    """
    h = xs[1:] - xs[:-1]
    rise = ys[1:] - ys[:-1]
    secant = rise / h
    slope = np.empty(xs.size)  # harmonic means of the neighbouring secants
    slope[0], slope[-1] = secant[0], secant[-1]
    np.multiply(secant[:-1], secant[1:], out=slope[1:-1])
    slope[1:-1] *= 2.0
    # a secant is 0 only where ys repeat by rounding (intervals of 1e-15 beside a larger u): 0, not 0/0
    slope[1:-1] /= np.maximum(secant[:-1] + secant[1:], TINY)
    # per interval: y = ys + t (c1 + t (c2 + t c3)), t in [0, 1]
    c1 = h * slope[:-1]
    c3 = h * slope[1:]
    c2 = 3.0 * rise - 2.0 * c1 - c3
    c3 += c1 - 2.0 * rise
    i = np.searchsorted(xs, x, side="right") - 1
    np.minimum(i, h.size - 1, out=i)
    t = x - xs[i]
    t /= h[i]
    out = c3[i]
    out *= t
    out += c2[i]
    out *= t
    out += c1[i]
    out *= t
    out += ys[i]
    return out


def sample_segments(evaluate: Segments, count: int, width: int, sampling: Sampling) -> tuple[np.ndarray, np.ndarray]:
    """Samples of `count` consecutive segments (rows of `width` link angles) joined into rows `(K, n)` (segment s ends where
    s+1 begins: that junction row is kept once), every angle step at most `sampling.max_step`,
    in about the fewest samples that allows; and `bounds (count+1,)`: segment s is rows
    `bounds[s]..bounds[s+1]` inclusive.

    Raises `ConstructionError` if an interval cannot be refined (a jump: the segment is not
    continuous), so a discontinuous segment never becomes a path, and `WorkLimitError` past
    `sampling.max_samples` samples, pilot included (before evaluating the samples over it).
    """
    max_step = sampling.max_step
    target = SAFETY * max_step
    pilot_rows, pilot = _pilot(evaluate, count, width, sampling)
    which, u, bounds = _placement(_settle(pilot, pilot_rows, evaluate, sampling, target), count, target)
    del pilot_rows, pilot
    sampling.charge(u.size)
    # room for refinement rows: untouched pages cost nothing, a second (K, n) array would
    buffer = np.empty((u.size + u.size // 8 + 64, width))
    store = _Rows(evaluate(which, u, buffer[: u.size]), buffer)
    steps = _row_steps(store.first)
    if steps.max() <= max_step:  # the placement was fine enough: the rows are in order
        return store.first, bounds
    a_id = np.arange(u.size - 1)
    a_u = np.where(which[:-1] == which[1:], u[:-1], 0.0)  # a junction starts the next segment at 0
    final = _Intervals(which[1:], a_u, u[1:], a_id, a_id + 1, steps)
    for _ in range(MAX_ROUNDS):
        bad = final.step > max_step
        if not bad.any():
            return _joined(store, final, count)
        worse = final.take(bad)
        span = worse.b_u - worse.a_u
        if span.min() < MIN_WIDTH:
            raise _discontinuous(float(worse.a_u[np.argmin(span)]), float(worse.step.max()))
        split = worse.split(np.minimum(np.ceil(worse.step / target), MAX_PARTS).astype(int), store,
                            evaluate, sampling)
        final = _Intervals.join([final.take(~bad), split])
    raise ConstructionError(NOT_CONVERGED)


#: What a sampling that cannot meet `max_step` within `MAX_ROUNDS` refinements says.
NOT_CONVERGED = "segment sampling did not converge"


def _discontinuous(u: float, step: float) -> ConstructionError:
    """The error for an interval near `u` whose step of `step` rad cannot be refined (a jump)."""
    return ConstructionError(f"segment is discontinuous near u = {u:.17g} (a step of {step:.3g} rad cannot be refined)")


def sample_lines(core: ModuleType, d_from: np.ndarray, delta: np.ndarray, sigma: np.ndarray,
                 chart_arrays: tuple[np.ndarray, np.ndarray, np.ndarray], base_angle: float,
                 sampling: Sampling) -> tuple[np.ndarray, np.ndarray]:
    """`sample_segments` of straight legs in a chart (as `planner.loop.flips.leg_segments` makes
    them: `d_from`, `delta` `(S, m-1)`, signs `sigma (S, m-2)`, the chart's `kernel_arrays` and
    base angle) in one call of the compiled core `core`: the same rows `(K, n)` and `bounds
    (S+1,)`, the same errors, and the samples counted in `sampling`."""
    L, unit_of_link, offsets = chart_arrays
    status, rows, bounds, used, u, step = core.sample_lines(
        np.ascontiguousarray(d_from, dtype=float), np.ascontiguousarray(delta, dtype=float),
        np.ascontiguousarray(sigma, dtype=np.int8), L, unit_of_link, offsets, base_angle,
        pilot_parameters(d_from.shape[0], unit_of_link.size), sampling.max_step, sampling.used,
        -1 if sampling.max_samples is None else sampling.max_samples, KERNEL_RULES)
    return kernel_answer(sampling, status, rows, used, u, step), bounds


def pilot_parameters(count: int, width: int) -> np.ndarray:
    """The pilot's parameters `(per + 1,)` in each of `count` segments of rows `width` wide (read-only)."""
    return _pilot_grid(1, _pilot_size(count, width))[1]


def kernel_answer(sampling: Sampling, status: int, rows: np.ndarray | None, used: int, u: float,
                  step: float) -> np.ndarray:
    """The rows of a compiled sampling (`planner._core.sample_lines`' answer), its samples counted in
    `sampling`; or the error `sample_segments` raises for its status."""
    sampling.used = used
    if status == 1:
        sampling.charge(0)  # past max_samples: its WorkLimitError
    if status == 2:
        raise _discontinuous(u, step)
    if status == 3 or rows is None:
        raise ConstructionError(NOT_CONVERGED)
    return rows


def _joined(store: _Rows, final: _Intervals, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The rows of all segments in order, junctions once, and each segment's first row."""
    order = np.lexsort((final.a_u, final.seg))
    seg = final.seg[order]
    ids = np.append(final.a_id[order], final.b_id[order][-1])
    # a segment's first interval starts at the previous segment's end: the same configuration
    bounds = np.append(np.searchsorted(seg, np.arange(count)), seg.size)
    if ids.size > store.buffer.shape[0]:
        rows = np.empty((ids.size, store.first.shape[1]))

        def gather(lo: int, hi: int) -> None:
            store.take(ids[lo:hi], out=rows[lo:hi])

        for_blocks(ids.size, rows.shape[1], gather)
        return rows, bounds
    # in place, from the end: the first rows keep their order and only move later, so a row is
    # read (with its block) before the blocks below it overwrite its old place
    rows = store.buffer[: ids.size]
    for lo, hi in reversed(list(row_blocks(ids.size, rows.shape[1]))):
        rows[lo:hi] = store.take(ids[lo:hi])
    return rows, bounds


def fewest_samples(path: np.ndarray, bounds: list[tuple[int, int]], max_step: float) -> int:
    """A lower bound on the samples any sampling of these moves needs with steps of at most
    `max_step`: each move's length in the largest-angle norm (the sum of its largest steps,
    which no finer sampling makes shorter than this) over `max_step`, rounded up, plus one.
    `path (K, n)` unwrapped, `bounds` each move's inclusive sample range."""
    cum = np.empty(path.shape[0])
    cum[0] = 0.0
    np.add.accumulate(largest_steps(path), out=cum[1:])
    at = cum.tolist()
    return 1 + sum(max(1, math.ceil((at[end] - at[first]) / max_step - 1e-9)) for first, end in bounds)


def assemble(start: np.ndarray, goal: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Make sampled rows `path (K, n)` (changed in place and returned) a path that begins at
    `start` and ends at `goal` (mod 2 pi): the first row is replaced by `start` as given,
    angles are unwrapped from it (every step is below pi), and the last row is replaced by
    `goal` on the branch that continues the path (in the compiled core where it runs; `path` C-contiguous).
    """
    core = kernels()
    if core is not None:
        core.unwrap_rows(path, np.ascontiguousarray(start, dtype=float), np.ascontiguousarray(goal, dtype=float))
        return path
    path[0] = start
    turns = np.zeros(path.shape[1])  # whole turns removed from the previous row so far
    previous = path[0].copy()  # the previous row as sampled
    for lo, hi in row_blocks(path.shape[0] - 1, path.shape[1]):
        block = path[lo + 1 : hi + 1]
        jumps = np.empty_like(block)
        jumps[0] = block[0] - previous
        np.subtract(block[1:], block[:-1], out=jumps[1:])
        previous = block[-1].copy()
        np.rint(jumps * (1.0 / TWO_PI), out=jumps)
        if block.shape[0] > SHORT_BLOCK:
            np.cumsum(jumps, axis=0, out=jumps)
            jumps += turns
            turns = jumps[-1].copy()
            jumps *= TWO_PI
            block -= jumps
        else:  # a few wide rows: NumPy's cumsum over rows is several times slower than this
            for r in range(block.shape[0]):
                turns += jumps[r]
                np.multiply(turns, TWO_PI, out=jumps[r])
                block[r] -= jumps[r]
    path[-1] = goal + TWO_PI * np.rint((path[-1] - goal) / TWO_PI)
    return path
