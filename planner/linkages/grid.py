"""Planning a linkage driven by two or more inputs (linkages.md section 4): a grid of cells over
the inputs' space (a torus for cranks that turn freely, a box otherwise), each cell certified by
interval arithmetic for every sign vector: inside (every discriminant above 0 over the whole
cell), outside, or neither.

Inside cells of one sign vector that share a face are joined (the segment between their centres
stays inside both). A sign flip of step k joins a cell inside for both signs through a neighbour
where only step k's discriminant reaches 0: along the segment from the cell's centre to a point
of the neighbour where it is certified negative, the discriminant is certified monotone where it
is not certified positive, so it vanishes once, at a dead point where the two assemblies coincide;
the motion goes there and back with the step flipped. Start and goal join the cells their
segments to the cells' centres are certified inside of. A search that exhausts the graph without
a path is resolution complete at that resolution (`searched.guarantee: "resolution"`).

Every sample is exact (the constructions at its inputs and signs); no coordinate moves more than
`max_step` between samples.
"""

from __future__ import annotations

import heapq
import itertools
import time
from dataclasses import dataclass

import numpy as np

from planner.errors import WorkLimitError
from planner.mechanism.errors import DriveError, MechanismError

from .circuits import BLOCK_ELEMENTS, all_signs, input_range
from .construct import Construction, half_width
from .interval import Box
from .motion import Configuration, LinkagePlan
from .sampling import Leg, LegSampler, join

__all__ = ["DEFAULT_RESOLUTION", "MAX_GRID_CELLS", "Lines", "drive_inputs", "grid_plan"]

#: Cells per input by the number of inputs (a request's `resolution` overrides it).
DEFAULT_RESOLUTION = {2: 48, 3: 14}
#: Most cells times sign vectors one search certifies (bounds its work and memory).
MAX_GRID_CELLS = 1 << 19
#: Pieces a segment is certified in (halved where undecided, down to `SEGMENT_DEPTH` times).
SEGMENT_PIECES = 16
SEGMENT_DEPTH = 6
#: Cells along an axis a flip may reach for its dead point; splits of its segment's first piece not
#: certified positive, and the pieces each split makes.
FLIP_REACH = 3
CROSSING_DEPTH = 16
CROSSING_SPLIT = 8


class Lines:
    """Straight segments over the inputs' space, certified by interval arithmetic."""

    def __init__(self, construction: Construction) -> None:
        self.c = construction
        a = len(construction.linkage.inputs)
        self.a = a
        ranges = [input_range(construction, i) for i in range(a)]
        self.lo = np.array([r[0] for r in ranges])
        self.hi = np.array([r[1] for r in ranges])
        self.periodic = np.array([r[2] for r in ranges])

    def point(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """`q` moved by periods to the copy nearest `p` (the same point for a periodic input)."""
        d = q - p
        period = self.hi - self.lo
        d = np.where(self.periodic, d - period * np.round(d / period), d)
        return p + d

    def segment_boxes(self, p: np.ndarray, q: np.ndarray, t0: np.ndarray, t1: np.ndarray, row: np.ndarray) -> list[Box]:
        """The discriminants (derivatives in t) over `p + t (q - p)`, t in `[t0, t1]` `(P,)`, each
        step tightened by its mean-value form about the piece's middle."""
        t = Box.variable(t0[None], t1[None])
        mid = 0.5 * (t0 + t1)[None]
        tm = Box.of(mid, mid, 1.0, 1.0)
        inputs = [t * float(q[i] - p[i]) + float(p[i]) for i in range(self.a)]
        centre = [tm * float(q[i] - p[i]) + float(p[i]) for i in range(self.a)]
        return self.c.boxes_of(inputs, row[None], (centre, half_width(t0[None], t1[None], mid)))

    def first_uncertified(self, p: np.ndarray, q: np.ndarray, row: np.ndarray) -> tuple[float, list[int]] | None:
        """None when every discriminant of sign vector `row` is certified above 0 along `p -> q`
        (natural or mean-value enclosures on pieces, halved where undecided); else where the first
        piece left undecided starts (t) and the steps not certified there."""
        t = np.linspace(0.0, 1.0, SEGMENT_PIECES + 1)
        a, b = t[:-1], t[1:]
        for depth in range(SEGMENT_DEPTH + 1):
            if not self.c.signed:
                return None
            boxes = self.segment_boxes(p, q, a, b, row)
            mid = 0.5 * (a + b)
            at = self.segment_boxes(p, q, mid, mid, row)
            ok = np.ones((len(boxes), a.size), bool)
            for k, (d, m) in enumerate(zip(boxes, at)):  # natural or mean-value form, whichever is certified
                lo = np.broadcast_to(d.lo, (1, a.size))[0]
                slope = np.maximum(np.abs(np.broadcast_to(d.dlo, (1, a.size))[0]), np.abs(np.broadcast_to(d.dhi, (1, a.size))[0]))
                mv = np.nextafter(np.broadcast_to(m.lo, (1, a.size))[0] - np.nextafter(slope * 0.5 * (b - a), np.inf), -np.inf)
                ok[k] = (lo > 0) | (mv > 0)
            good = ok.all(axis=0)
            if good.all():
                return None
            bad = ~good
            if depth == SEGMENT_DEPTH:
                first = int(np.argmin(np.where(bad, a, np.inf)))
                return float(a[first]), np.flatnonzero(~ok[:, first]).tolist()
            mid = 0.5 * (a[bad] + b[bad])
            a, b = np.concatenate([a[bad], mid]), np.concatenate([mid, b[bad]])
        return None

    def certified_inside(self, p: np.ndarray, q: np.ndarray, row: np.ndarray) -> bool:
        """Whether every discriminant of sign vector `row` is certified above 0 along `p -> q`."""
        return self.first_uncertified(p, q, row) is None

    def crossing(self, p: np.ndarray, q: np.ndarray, row: np.ndarray, k: int) -> tuple[float, float] | None:
        """A bracket `[t0, t1]` of where step k's discriminant first vanishes along `p -> q`
        (positive at p, negative at q), certified: every piece before it is certified positive
        (natural or mean-value enclosure), and the discriminant is monotone on it with certified
        signs at its ends; None when that cannot be certified within `CROSSING_DEPTH` splits of
        the first piece not certified positive (each into `CROSSING_SPLIT`)."""
        t = np.linspace(0.0, 1.0, SEGMENT_PIECES * 4 + 1)
        a, b = t[:-1], t[1:]
        positive, root = self._crossing_status(p, q, row, k, a, b)
        for _ in range(CROSSING_DEPTH):
            if positive.all():
                return None
            first = int(np.argmax(~positive))
            if root[first]:
                return float(a[first]), float(b[first])
            e = np.linspace(a[first], b[first], CROSSING_SPLIT + 1)
            pos, rt = self._crossing_status(p, q, row, k, e[:-1], e[1:])
            a = np.concatenate([a[:first], e[:-1], a[first + 1:]])
            b = np.concatenate([b[:first], e[1:], b[first + 1:]])
            positive = np.concatenate([positive[:first], pos, positive[first + 1:]])
            root = np.concatenate([root[:first], rt, root[first + 1:]])
        return None

    def _crossing_status(self, p: np.ndarray, q: np.ndarray, row: np.ndarray, k: int, a: np.ndarray,
                         b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per piece `[a, b]` of `p -> q`: step k's discriminant certified positive, and certified
        to cross 0 once (monotone, positive at a, negative at b); one evaluation of the pieces,
        their middles and their ends."""
        P = a.size
        mid = 0.5 * (a + b)
        d = self.segment_boxes(p, q, np.concatenate([a, mid, a, b]), np.concatenate([b, mid, a, b]), row)[k]
        lo = np.broadcast_to(d.lo, (1, 4 * P))[0]
        hi = np.broadcast_to(d.hi, (1, 4 * P))[0]
        slope = np.maximum(np.abs(np.broadcast_to(d.dlo, (1, 4 * P))[0, :P]), np.abs(np.broadcast_to(d.dhi, (1, 4 * P))[0, :P]))
        mv = np.nextafter(lo[P:2 * P] - np.nextafter(slope * 0.5 * (b - a), np.inf), -np.inf)
        positive = (lo[:P] > 0) | (mv > 0)
        mono = np.broadcast_to(d.derivative_nonzero(), (1, 4 * P))[0, :P]
        return positive, mono & (lo[2 * P:3 * P] > 0) & (hi[3 * P:] < 0)

    def dead_point(self, p: np.ndarray, q: np.ndarray, row: np.ndarray, k: int, bracket: tuple[float, float]) -> float:
        """Where in the certified `bracket` of `crossing` step k's float discriminant changes sign
        (bisection to the last bit)."""
        lo_t, hi_t = bracket
        for _ in range(200):
            mid = 0.5 * (lo_t + hi_t)
            if not lo_t < mid < hi_t:
                break
            _, D = self.c.positions((p + mid * (q - p))[None], row)
            if D[0, k] > 0:
                lo_t = mid
            else:
                hi_t = mid
        return lo_t


class _Grid(Lines):
    """The cells over the inputs and their certificates (for every sign vector)."""

    def __init__(self, construction: Construction, resolution: int | None) -> None:
        super().__init__(construction)
        a = self.a
        self.r = int(resolution or DEFAULT_RESOLUTION.get(a, 8))
        self.signs = all_signs(len(construction.signed))
        S = self.signs.shape[0]
        if S * self.r ** a > MAX_GRID_CELLS:
            raise WorkLimitError(f"the grid of {self.r}^{a} cells for {S} sign vectors passes the {MAX_GRID_CELLS:,} the "
                                 "search may certify: lower `resolution`", "resolution")
        self.width = (self.hi - self.lo) / self.r
        idx = np.array(list(itertools.product(range(self.r), repeat=a)))  # (N, a)
        self.index = idx
        cell_lo = self.lo + idx * self.width
        cell_hi = cell_lo + self.width
        self.centres = 0.5 * (cell_lo + cell_hi)
        N = idx.shape[0]
        self.inside: np.ndarray = np.ones((S, N), bool)  # (S, N): every discriminant above 0 over the cell
        self.positive: np.ndarray = np.zeros((0, S, N), bool)  # (m, S, N): this one above 0
        self.zero: np.ndarray = np.zeros((0, S, N), bool)  # (m, S, N): this one may vanish there
        if construction.signed:
            lo, hi = np.empty((len(construction.signed), S, N)), np.empty((len(construction.signed), S, N))
            block = max(1, BLOCK_ELEMENTS // S)
            for c0 in range(0, N, block):  # blocks of cells: an evaluation's arrays stay small
                lo[:, :, c0:c0 + block], hi[:, :, c0:c0 + block] = self._enclosures(cell_lo[c0:c0 + block], cell_hi[c0:c0 + block])
            self.inside = np.asarray((lo > 0).all(axis=0))
            self.positive = np.asarray(lo > 0)
            self.zero = np.asarray((lo <= 0) & (hi >= 0))
        self.evaluated = S * N

    def _enclosures(self, cell_lo: np.ndarray, cell_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every discriminant's bounds `(m, S, N)` over each cell: the natural enclosure intersected
        with the mean-value form, the value at the centre plus each input's partial derivative over
        the cell (one evaluation per input) times half the cell's width."""
        S, N, a = self.signs.shape[0], cell_lo.shape[0], self.a
        centre = 0.5 * (cell_lo + cell_hi)
        at = self.c.boxes_of([Box.of(centre[:, i][None], centre[:, i][None]) for i in range(a)], self.signs)
        lo = np.stack([np.broadcast_to(d.lo, (S, N)) for d in at])
        hi = np.stack([np.broadcast_to(d.hi, (S, N)) for d in at])
        spread = np.zeros_like(lo)
        natural_lo, natural_hi = np.full_like(lo, -np.inf), np.full_like(lo, np.inf)
        for i in range(a):
            boxes = self.c.boxes_of([Box.of(cell_lo[:, j][None], cell_hi[:, j][None], float(i == j), float(i == j))
                                     for j in range(a)], self.signs)
            if i == 0:
                natural_lo = np.stack([np.broadcast_to(d.lo, (S, N)) for d in boxes])
                natural_hi = np.stack([np.broadcast_to(d.hi, (S, N)) for d in boxes])
            slope = np.stack([np.maximum(np.abs(np.broadcast_to(d.dlo, (S, N))), np.abs(np.broadcast_to(d.dhi, (S, N))))
                              for d in boxes])
            with np.errstate(invalid="ignore", over="ignore"):
                spread = np.nextafter(spread + np.nextafter(slope * (0.5 * (cell_hi[:, i] - cell_lo[:, i])), np.inf), np.inf)
        spread = np.where(np.isnan(spread), np.inf, spread)
        return (np.maximum(natural_lo, np.nextafter(lo - spread, -np.inf)),
                np.minimum(natural_hi, np.nextafter(hi + spread, np.inf)))

    def inside_both(self, row: int, n: int) -> bool:
        """Whether cell n is inside for `row` and for some row that differs in one sign."""
        return bool(self.inside[row, n])

    def flat(self, cell: np.ndarray) -> int:
        """A cell's index from its `(a,)` multi-index."""
        return int(np.ravel_multi_index(tuple(cell), (self.r,) * self.a))

    def cell_of(self, p: np.ndarray) -> np.ndarray:
        return np.clip(np.floor((p - self.lo) / self.width).astype(int), 0, self.r - 1)

    def neighbours(self, n: int) -> list[int]:
        """The cells sharing a face with cell `n` (across a periodic input's ends too)."""
        out = []
        base = self.index[n]
        for i in range(self.a):
            for step in (-1, 1):
                m = base.copy()
                m[i] += step
                if not 0 <= m[i] < self.r:
                    if not self.periodic[i]:
                        continue
                    m[i] %= self.r
                out.append(self.flat(m))
        return out

def grid_plan(construction: Construction, start: Configuration, goal: Configuration, max_step: float,
              max_samples: int | None, resolution: int | None, search_seconds: float) -> LinkagePlan:
    """The motion from `start` to `goal` over the certified grid, or `exists: None` with what was
    searched when the grid holds no path (`stats["searched"]`)."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # unbounded enclosures are infinite on purpose
        return _grid_plan(construction, start, goal, max_step, max_samples, resolution, search_seconds)


def _grid_plan(construction: Construction, start: Configuration, goal: Configuration, max_step: float,
               max_samples: int | None, resolution: int | None, search_seconds: float) -> LinkagePlan:
    t0 = time.perf_counter()
    check_inputs(construction)
    grid = _Grid(construction, resolution)
    S = grid.signs.shape[0]
    rows = {tuple(int(v) for v in grid.signs[s]): s for s in range(S)}
    ps, pg = np.array(start.values), np.array(goal.values)
    s_row, g_row = rows[start.signs], rows[goal.signs]
    # nodes: (sign row, cell); the start and goal join the inside cells their segments are certified to
    ends = {}
    for name, p, row in (("start", ps, s_row), ("goal", pg, g_row)):
        home = grid.flat(grid.cell_of(p))
        joins = [n for n in [home, *grid.neighbours(home)] if grid.inside[row, n]
                 and grid.certified_inside(p, grid.point(p, grid.centres[n]), grid.signs[row])]
        ends[name] = joins
    searched = {"method": "grid", "resolution": grid.r, "cell": float(np.max(grid.width)), "samples": grid.evaluated}
    legs = _search(grid, ps, s_row, ends["start"], pg, g_row, ends["goal"], t0, search_seconds)
    searched["seconds"] = time.perf_counter() - t0
    if legs is None:
        complete = bool(ends["start"]) and bool(ends["goal"]) and time.perf_counter() - t0 <= search_seconds
        searched["guarantee"] = "resolution" if complete else "none"
        why = ("the certified grid holds no motion between them at this resolution" if complete else
               "the start or the goal is in no cell certified at this resolution" if not (ends["start"] and ends["goal"])
               else "the search ran out of time")
        return LinkagePlan(None, None, None, None, {}, reason=why, stats={"searched": searched})
    searched["guarantee"] = "resolution"
    return _assemble(construction, legs, max_step, max_samples, searched)


def _search(grid: _Grid, ps, s_row, s_cells, pg, g_row, g_cells, t0: float, seconds: float) -> list[Leg] | None:
    """A* over (sign row, cell) from the start's cells to the goal's; the legs of the path."""
    goal_nodes = {(g_row, n) for n in g_cells}
    target = grid.index[g_cells[0]] if g_cells else None

    def h(n: int) -> float:  # A*: the cells still to cross (a lower bound of the cost)
        if target is None:
            return 0.0
        d = np.abs(grid.index[n] - target)
        d = np.where(grid.periodic, np.minimum(d, grid.r - d), d)
        return float(max(d.sum() - 1, 0))

    dist: dict[tuple[int, int], float] = {}
    prev: dict[tuple[int, int], tuple[tuple[int, int] | None, list[Leg] | _Flip]] = {}
    heap: list[tuple[float, tuple[int, int]]] = []
    signs = [tuple(int(v) for v in grid.signs[s]) for s in range(grid.signs.shape[0])]
    for n in s_cells:
        c = grid.point(ps, grid.centres[n])
        node = (s_row, n)
        dist[node] = float(np.linalg.norm((c - ps) / grid.width))
        prev[node] = (None, [Leg(signs[s_row], tuple(ps), tuple(c))])
        heapq.heappush(heap, (dist[node] + h(n), node))
    flips_tried: set[tuple[int, int, int, int]] = set()
    while heap:
        if time.perf_counter() - t0 > seconds:
            return None
        f, node = heapq.heappop(heap)
        row, n = node
        cost = dist[node]
        if f > cost + h(n) + 1e-12:
            continue
        if node in goal_nodes:
            c = grid.centres[n]
            legs = _legs(grid, prev, node)
            return legs + [Leg(signs[row], tuple(c), tuple(grid.point(c, pg)))]
        here = grid.centres[n]
        for m in grid.neighbours(n):
            if grid.inside[row, m]:
                _push(heap, dist, prev, (row, m), cost + 1.0, h(m), node,
                      [Leg(signs[row], tuple(here), tuple(grid.point(here, grid.centres[m])))])
        # flips of step k: toward the cells along an axis where only step k's discriminant may vanish
        if not grid.inside_both(row, n):
            continue
        for axis, step in itertools.product(range(grid.a), (-1, 1)):
            if (row, n, axis, step) in flips_tried:
                continue
            flips_tried.add((row, n, axis, step))
            found = _flip_along(grid, row, n, axis, step)
            if found is not None:
                orow, flip = found
                _push(heap, dist, prev, (orow, n), cost + 0.5, h(n), node, flip)
    return None


def _row(grid: _Grid, signs: np.ndarray) -> int:
    return int(np.flatnonzero((grid.signs == signs[None]).all(axis=1))[0])


def _flip_along(grid: _Grid, row: int, n: int, axis: int, step: int) -> tuple[int, _Flip] | None:
    """From cell n's centre along `axis` (up to `FLIP_REACH` cells) to a dead point of the one step
    whose discriminant reaches 0 there, and back with that step flipped: the other row and the legs."""
    here = grid.centres[n]
    k = -1
    cell = grid.index[n].copy()
    width = grid.width
    for _ in range(FLIP_REACH):
        cell[axis] += step
        if not 0 <= cell[axis] < grid.r:
            if not grid.periodic[axis]:
                return None
            cell[axis] %= grid.r
        m = grid.flat(cell)
        zero = np.flatnonzero(grid.zero[:, row, m])
        if zero.size > 1 or (zero.size == 1 and k >= 0 and zero[0] != k):
            return None
        if zero.size == 0:  # an inside cell flips from its own centre when it is popped; an outside one blocks
            return None
        k = int(zero[0])
        other = grid.signs[row].copy()
        other[k] = -other[k]
        orow = _row(grid, other)
        if not (grid.inside[orow, n] and np.delete(grid.positive[:, row, m], k).all()
                and np.delete(grid.positive[:, orow, m], k).all()):
            return None
        lo = grid.centres[m] - 0.5 * width
        for q in [grid.centres[m], *(lo + np.array(c) * width for c in itertools.product((0.0, 1.0), repeat=grid.a))]:
            qq = grid.point(here, q)
            _, D = grid.c.positions(qq[None], grid.signs[row])
            if not D[0, k] < 0:
                continue
            bracket = grid.crossing(here, qq, grid.signs[row], k)
            if bracket is None:
                continue
            return orow, _Flip(row, orow, k, here, qq, bracket)
    return None


@dataclass(frozen=True)
class _Flip:
    """A flip of step `k` found by the search, from cell centre `here` toward `toward` and back:
    its dead point is bisected in its certified `bracket` only if the path uses it."""

    row: int
    orow: int
    k: int
    here: np.ndarray
    toward: np.ndarray
    bracket: tuple[float, float]

    def legs(self, grid: _Grid) -> list[Leg]:
        t = grid.dead_point(self.here, self.toward, grid.signs[self.row], self.k, self.bracket)
        dead = tuple(self.here + t * (self.toward - self.here))
        a = tuple(int(v) for v in grid.signs[self.row])
        b = tuple(int(v) for v in grid.signs[self.orow])
        return [Leg(a, tuple(self.here), dead, -1, self.k), Leg(b, dead, tuple(self.here), self.k, -1)]


def _push(heap, dist, prev, node, cost, heuristic, before, legs) -> None:
    if cost < dist.get(node, np.inf):
        dist[node] = cost
        prev[node] = (before, legs)
        heapq.heappush(heap, (cost + heuristic, node))


def _legs(grid: _Grid, prev, node) -> list[Leg]:
    out: list[Leg] = []
    while node is not None:
        before, legs = prev[node]
        out = (legs.legs(grid) if isinstance(legs, _Flip) else legs) + out
        node = before
    return out


def _assemble(construction: Construction, legs: list[Leg], max_step: float, max_samples: int | None,
              searched: dict | None) -> LinkagePlan:
    legs = [leg for leg in legs if leg.flat0 >= 0 or leg.flat1 >= 0
            or not np.allclose(leg.p0, leg.p1, rtol=0, atol=1e-15)]  # a start or goal at a cell's centre
    Q, X, signs, starts = join(LegSampler(construction, max_step, max_samples), legs)
    dead = [{"sample": starts[i], "step": leg.flat0, "joint": construction.signed[leg.flat0].joint,
             "links": list(construction.signed[leg.flat0].links), "values": list(leg.p0)}
            for i, leg in enumerate(legs) if leg.flat0 >= 0]
    stats: dict = {"samples": int(Q.shape[0]), "segments": len(legs)}
    if searched is not None:
        stats["searched"] = searched
    return LinkagePlan(True, Q, X, signs, {}, dead_points=dead, stats=stats)


def drive_inputs(construction: Construction, start: Configuration, target: tuple[float, ...], max_step: float,
                 max_samples: int | None, words=None) -> LinkagePlan:
    """Every input driven from `start` to `target` `(a,)` together, in a straight line (the shorter
    way round for a crank that turns freely), on the start's assembly: certified inside all the way,
    or a DriveError naming where and which dyad the line cannot be certified through (`words(k)`
    words a step)."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        check_inputs(construction)
        lines = Lines(construction)
        p = np.array(start.values)
        q = lines.point(p, np.array(target))
        row = np.array(start.signs, dtype=float)
        failed = lines.first_uncertified(p, q, row)
        if failed is not None:
            t, steps = failed
            where = p + t * (q - p)
            named = ", ".join(words(k) if words is not None else f"step {k}" for k in steps)
            raise DriveError(f"driving the inputs straight to {list(target)} leaves the start's assembly (or cannot be "
                             f"certified on it) near inputs {where.round(9).tolist()}: {named} at or past a dead point "
                             "there; give a goal configuration to search the grid of the inputs", "goal")
        return _assemble(construction, [Leg(tuple(start.signs), tuple(p), tuple(q))], max_step, max_samples, None)


def check_inputs(construction: Construction) -> None:
    """Refuse a linkage whose inputs the grid cannot cover (more than three), or with a PRP dyad
    whose slots turn against each other (the grid's cells do not certify them apart)."""
    if len(construction.linkage.inputs) > 3:
        raise MechanismError(f"`mechanism.inputs`: the grid over the inputs covers two or three; this linkage has "
                             f"{len(construction.linkage.inputs)}", "mechanism.inputs")
    if construction.guarded:
        s = construction.guarded[0]
        raise MechanismError(f"`mechanism`: link {s.links[0]!r} slides along {s.links[1]!r} and joint {s.joint!r} in a slot "
                             "that turns against that track: with two or more inputs nbar plans such a PRP dyad only when "
                             "both slots are on one body", "mechanism")
