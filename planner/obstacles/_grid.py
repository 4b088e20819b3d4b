"""Resolution-complete search among obstacles in reachable-distance space (obstacles.md section 4).

A chart of single links gives every configuration as diagonals `d` in the convex polytope D and
a sign per triangle. The grid's nodes are the centres of `resolution` cells per free diagonal
that lie in D, once per sign vector; a node is kept when its configuration is clear. Edges are
exact closed motions: a straight line in D to a neighbouring node (signs held), and a flip, which
goes straight to a point of the face where one triangle is degenerate (one diagonal moved by at
most a cell), switches that sign there and comes straight back. An edge counts only when the
clearance check certifies it (the travel bound of section 2 on samples of the line, refined up to
`_lines.LINE_SAMPLES`). Start and goal join their nearest nodes by straight lines. A breadth-first search
over certified edges then either finds a path or exhausts every node the start can reach: "no
path through this grid".
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np

from planner import clock
from planner.errors import OptionError, PathError
from planner.loop.chart import MIN_DIAGONAL, Chart
from planner.loop.flips import Leg, resolve_signs
from planner.loop.linkage import Linkage
from planner.loop.sampling import Sampling

from ._lines import certify_legs, certify_lines, chart_for
from .clearance import Clearance, is_clear
from .model import Obstacles, link_clearance

__all__ = ["DEFAULT_RESOLUTION", "GridAnswer", "MAX_NODES", "finer_resolution", "grid_nodes", "grid_resolution",
           "grid_search"]

#: Cells per free diagonal by the number of free diagonals (n - 3); more cells cost about
#: `resolution ** (n - 3) * 2 ** (n - 2)` nodes.
DEFAULT_RESOLUTION = {1: 64, 2: 24, 3: 12, 4: 7}
#: The most nodes a grid may have (a bound on the search's memory, about 1 kB per node).
MAX_NODES = 1 << 18
#: A finer grid has at least this many times the cells per free diagonal (else it is not searched).
MIN_REFINEMENT = 1.25
#: A start or goal joins this many nearest nodes of its signs (2 ** (n - 3) plus two).
EXTRA_JOINS = 2
#: Edges a found path may fail the final check on before the search gives up.
RETRIES = 8


@dataclass(frozen=True)
class GridAnswer:
    """What the grid search found: the certified path's `cleared` (a `Clearance`: the path
    `(K, n)` with its certified clearance) or None, the configurations it evaluated (`samples`),
    `resolution` (cells per free diagonal), `cell` (the widest cell, in the lengths' units),
    whether it `exhausted` the start's reachable nodes and its `seconds`."""

    cleared: Clearance | None
    samples: int
    resolution: int
    cell: float
    exhausted: bool
    seconds: float

    @property
    def path(self) -> np.ndarray | None:
        return None if self.cleared is None else self.cleared.path


def grid_nodes(k: int, resolution: int) -> int:
    """The nodes of a grid of `resolution` cells per free diagonal for `k = n - 3` free diagonals
    (at most: the cells outside the polytope are dropped)."""
    return int(resolution) ** max(k, 0) * 2 ** max(k + 1, 0)


def finer_resolution(k: int, resolution: int) -> int | None:
    """The next grid the search refines to after `resolution` is exhausted: twice the cells per
    free diagonal, or as many as `MAX_NODES` allows if that is at least `MIN_REFINEMENT` times
    more; None when no such grid fits."""
    finer = 2 * resolution
    while finer > resolution and grid_nodes(k, finer) > MAX_NODES:
        finer -= 1
    return finer if finer >= MIN_REFINEMENT * resolution else None


def grid_resolution(k: int, resolution: object) -> int:
    """The grid's cells per free diagonal for `k = n - 3` free diagonals: `resolution` (an
    integer >= 2 with at most `MAX_NODES` nodes), else `DEFAULT_RESOLUTION`."""
    if resolution is None:
        return DEFAULT_RESOLUTION.get(k, 2)
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)) or resolution < 2:
        raise OptionError(f"`resolution` must be an integer >= 2 (grid cells per free diagonal), got {resolution!r}",
                          "resolution")
    nodes = grid_nodes(k, int(resolution))
    if k <= max(DEFAULT_RESOLUTION) and nodes > MAX_NODES:  # longer chains are not searched on a grid
        raise OptionError(f"`resolution` {resolution} gives {nodes} grid nodes for {k + 3} links, more than "
                          f"{MAX_NODES}: ask for fewer cells", "resolution")
    return int(resolution)


def _free_bounds(L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`lo, hi (m-3,)`: the range of each free diagonal `d[1..m-3]` (the reach of the links up to
    it, intersected with the reach of the links after it)."""
    pre_sum, pre_max = np.cumsum(L), np.maximum.accumulate(L)
    suf_sum, suf_max = np.cumsum(L[::-1])[::-1], np.maximum.accumulate(L[::-1])[::-1]
    i = np.arange(1, L.size - 2)
    lo = np.maximum(np.maximum(0.0, 2 * pre_max[i] - pre_sum[i]), np.maximum(0.0, 2 * suf_max[i + 1] - suf_sum[i + 1]))
    hi = np.minimum(pre_sum[i], suf_sum[i + 1])
    return lo, hi


def _in_polytope(L: np.ndarray, d: np.ndarray, tol: float) -> np.ndarray:
    """Which rows of diagonals `d (P, m-1)` satisfy every triangle inequality (to `tol`)."""
    a, b, c = d[:, :-1], d[:, 1:], L[1:-1]
    return ((b <= a + c + tol) & (b >= np.abs(a - c) - tol)).all(axis=1)


def _face_points(L: np.ndarray, d: np.ndarray, cell: np.ndarray, floor: float, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """For each grid point `d (P, m-1)` and triangle t: a point of D `(P, m-2, m-1)` where that
    triangle is degenerate, reached by moving one free diagonal by at most its cell width `cell
    (m-3,)`, and whether there is one `(P, m-2)`."""
    P, m1 = d.shape
    tris = m1 - 1
    best = np.full((P, tris), np.inf)
    face = np.repeat(d[:, None, :], tris, axis=1)
    for t in range(tris):  # triangle t has sides d[t], L[t+1], d[t+1]
        c = L[t + 1]
        options = []
        if t + 1 <= m1 - 2:  # d[t+1] is free
            for v in (d[:, t] + c, np.abs(d[:, t] - c)):
                options.append((t + 1, v))
        if t >= 1:  # d[t] is free
            for v in (d[:, t + 1] - c, d[:, t + 1] + c, c - d[:, t + 1]):
                options.append((t, v))
        for axis, v in options:
            moved = np.abs(v - d[:, axis])
            f = d.copy()
            f[:, axis] = v
            ok = (moved <= cell[axis - 1]) & (v >= floor) & _in_polytope(L, f, tol) & (moved < best[:, t])
            best[ok, t] = moved[ok]
            face[ok, t] = f[ok]
    return face, np.isfinite(best)


class _Grid:
    """The nodes of one chart's grid and their clearances (see the module's docstring)."""

    def __init__(self, chart: Chart, linkage: Linkage, obstacles: Obstacles, resolution: int) -> None:
        L = chart.unit_lengths
        m = L.size
        k = m - 3
        self.chart, self.linkage, self.obstacles = chart, linkage, obstacles
        self.k, self.resolution = k, resolution
        tol = 1e-12 * chart.total
        self.floor = MIN_DIAGONAL * chart.total
        lo, hi = _free_bounds(L)
        self.lo, self.cell = lo, (hi - lo) / resolution
        axes = [lo[i] + (np.arange(resolution) + 0.5) * self.cell[i] for i in range(k)]
        cells = np.stack(np.meshgrid(*[np.arange(resolution)] * k, indexing="ij"), axis=-1).reshape(-1, k)
        d = np.empty((cells.shape[0], m - 1))
        d[:, 0], d[:, -1] = L[0], L[-1]
        for i in range(k):
            d[:, i + 1] = axes[i][cells[:, i]]
        keep = _in_polytope(L, d, -tol) & (d.min(axis=1) > self.floor)
        self.d, self.cells = d[keep], cells[keep]
        self.lookup = np.full(resolution ** k, -1)
        self.lookup[self._flat(self.cells)] = np.arange(self.d.shape[0])
        self.signs = np.array(list(itertools.product((1, -1), repeat=m - 2)), dtype=np.int8).reshape(-1, m - 2)
        self.faces, self.can_flip = _face_points(L, self.d, self.cell, self.floor, tol)
        P, S = self.d.shape[0], self.signs.shape[0]
        self.angles = chart.angles(np.repeat(self.d, S, axis=0), np.tile(self.signs, (P, 1)))  # node p * S + s
        dist, _ = link_clearance(linkage, self.angles, obstacles)
        self.clear = dist[:, 1:] - obstacles.margin
        self.ok: np.ndarray = np.asarray(is_clear(self.clear, obstacles.margin).all(axis=1))
        self.evaluated = self.angles.shape[0]

    def _flat(self, cells: np.ndarray) -> np.ndarray:
        return np.ravel_multi_index(tuple(cells.T), (self.resolution,) * self.k) if self.k else np.zeros(len(cells), int)

    @property
    def sign_count(self) -> int:
        return self.signs.shape[0]

    def neighbours(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Edges out of `nodes (F,)`: `(from, to, kind)`, kind `-1` for a grid step, `t` for the
        flip of triangle t."""
        S = self.sign_count
        p, s = np.divmod(nodes, S)
        out_from, out_to, out_kind = [], [], []
        for i in range(self.k):
            for step in (-1, 1):
                c = self.cells[p].copy()
                c[:, i] += step
                inside = (c[:, i] >= 0) & (c[:, i] < self.resolution)
                q = np.full(p.size, -1)
                q[inside] = self.lookup[self._flat(c[inside])]
                has = q >= 0
                out_from.append(nodes[has])
                out_to.append(q[has] * S + s[has])
                out_kind.append(np.full(int(has.sum()), -1))
        m2 = self.signs.shape[1]
        for t in range(m2):
            has = self.can_flip[p, t]
            flipped = self.signs[s[has]].copy()
            flipped[:, t] *= -1
            target = _rows_of(flipped)
            out_from.append(nodes[has])
            out_to.append(p[has] * S + target)
            out_kind.append(np.full(int(has.sum()), t))
        return np.concatenate(out_from), np.concatenate(out_to), np.concatenate(out_kind)

    def edge_legs(self, a: int, b: int, kind: int) -> list[Leg]:
        """The legs of one edge between nodes `a` and `b`."""
        S = self.sign_count
        pa, sa = divmod(a, S)
        pb, sb = divmod(b, S)
        if kind < 0:
            return [Leg(self.d[pa], self.d[pb], self.signs[sa], ())]
        f = self.faces[pa, kind]
        return [Leg(self.d[pa], f, self.signs[sa], (kind,)), Leg(f, self.d[pa], self.signs[sb], ())]


def _rows_of(rows: np.ndarray) -> np.ndarray:
    """The index in `_Grid.signs` (the product order of (+1, -1)) of each sign vector of `rows
    (R, m-2)` (no zeros)."""
    weights = 1 << np.arange(rows.shape[-1] - 1, -1, -1)
    return (rows < 0).astype(int) @ weights


def _joins(grid: _Grid, d: np.ndarray, sigma: np.ndarray) -> tuple[np.ndarray, int]:
    """Nodes that configuration `(d, sigma)` joins by certified straight lines, for each sign
    vector it has (a degenerate sign, 0, counts as either)."""
    zero = np.flatnonzero(sigma == 0)
    scale = np.where(grid.cell > 0, grid.cell, 1.0)
    near = np.argsort((((grid.d[:, 1:-1] - d[1:-1]) / scale) ** 2).sum(axis=1))[: 2 ** grid.k + EXTRA_JOINS]
    found, used = [], 0
    for fill in itertools.product((1, -1), repeat=zero.size):
        s = sigma.copy()
        s[zero] = fill
        nodes = near * grid.sign_count + int(_rows_of(s))
        nodes = nodes[grid.ok[nodes]]
        if not nodes.size:
            continue
        ok, u = certify_lines(grid.chart, grid.linkage, grid.obstacles, np.repeat(d[None], nodes.size, 0), grid.d[nodes // grid.sign_count],
                              np.repeat(s[None], nodes.size, 0))
        used += u
        found.append(nodes[ok])
    return (np.concatenate(found) if found else np.zeros(0, int)), used


def _search(grid: _Grid, starts: np.ndarray, goals: np.ndarray, blocked: set[tuple[int, int]],
            deadline: float) -> tuple[list[tuple[int, int, int]] | None, int, bool]:
    """Breadth-first search from `starts` to any of `goals` over certified edges (not those in
    `blocked`): the edges `(from, to, kind)` of a path, configurations evaluated, and whether the
    search ran to the end (False: out of time)."""
    N = grid.angles.shape[0]
    parent = np.full(N, -2)
    kind_of = np.full(N, -1)
    parent[starts] = -1
    is_goal = np.zeros(N, dtype=bool)
    is_goal[goals] = True
    frontier, used = np.unique(starts), 0

    def path_to(node: int) -> list[tuple[int, int, int]]:
        edges = []
        while parent[node] >= 0:
            edges.append((int(parent[node]), node, int(kind_of[node])))
            node = int(parent[node])
        return edges[::-1]

    reached = frontier[is_goal[frontier]]
    while frontier.size:
        if reached.size:
            return path_to(int(reached[0])), used, True
        if clock.now() > deadline:
            return None, used, False
        a, b, kind = grid.neighbours(frontier)
        fresh = grid.ok[b] & (parent[b] == -2)
        if blocked:
            fresh &= np.array([(int(x), int(y)) not in blocked for x, y in zip(a, b, strict=True)], dtype=bool)
        a, b, kind = a[fresh], b[fresh], kind[fresh]
        ok, used_now = _certify_edges(grid, a, b, kind)
        used += used_now
        a, b, kind = a[ok], b[ok], kind[ok]
        b, first = np.unique(b, return_index=True)
        parent[b], kind_of[b] = a[first], kind[first]
        frontier = b
        reached = b[is_goal[b]]
    return None, used, True


def _certify_edges(grid: _Grid, a: np.ndarray, b: np.ndarray, kind: np.ndarray) -> tuple[np.ndarray, int]:
    """Which edges `a -> b` of kinds `kind (E,)` are certified clear."""
    S = grid.sign_count
    pa, sa = np.divmod(a, S)
    pb, sb = np.divmod(b, S)
    ok = np.zeros(a.size, dtype=bool)
    step = kind < 0
    if step.any():
        ok[step], used = certify_lines(grid.chart, grid.linkage, grid.obstacles, grid.d[pa[step]], grid.d[pb[step]], grid.signs[sa[step]])
    else:
        used = 0
    flip = np.flatnonzero(~step)
    if flip.size:
        f = grid.faces[pa[flip], kind[flip]]
        there, u1 = certify_lines(grid.chart, grid.linkage, grid.obstacles, grid.d[pa[flip]], f, grid.signs[sa[flip]])
        back, u2 = certify_lines(grid.chart, grid.linkage, grid.obstacles, f, grid.d[pa[flip]], grid.signs[sb[flip]])
        ok[flip] = there & back
        used += u1 + u2
    return ok, used


def grid_search(linkage: Linkage, start: np.ndarray, goal: np.ndarray, obstacles: Obstacles, sampling: Sampling,
                resolution: int | None, deadline: float) -> GridAnswer:
    """Search a grid of `resolution` cells per free diagonal (default `DEFAULT_RESOLUTION`) for
    a certified path from `start` to `goal` `(n,)` (both closed and clear) among `obstacles`.

    The path `(K, n)` it returns meets the path contract with `sampling.max_step` and has passed
    `check_clearance` (its added samples included, at most `sampling.max_samples`); None when the grid holds no certified path
    from start to goal (`exhausted`) or the `deadline` (a `perf_counter` time) came first.
    """
    began = time.perf_counter()
    n = linkage.n
    k = n - 3
    r = grid_resolution(k, resolution)
    L = linkage.lengths / linkage.total
    found = chart_for(L, start, goal)
    cell_width = float("nan")
    if found is None or k < 1:
        return GridAnswer(None, 0, r, cell_width, False, time.perf_counter() - began)
    chart, d_s, s_s, d_g, s_g = found
    grid = _Grid(chart, linkage, obstacles, r)
    cell_width = float(grid.cell.max() * linkage.total)
    used = grid.evaluated
    starts, u1 = _joins(grid, d_s, s_s)
    goals, u2 = _joins(grid, d_g, s_g)
    used += u1 + u2
    blocked: set[tuple[int, int]] = set()
    for _ in range(RETRIES):
        edges, u, finished = _search(grid, starts, goals, blocked, deadline)
        used += u
        if edges is None:
            return GridAnswer(None, used, r, cell_width, finished, time.perf_counter() - began)
        first = edges[0][0] if edges else int(np.intersect1d(starts, goals)[0])
        last = edges[-1][1] if edges else first
        S = grid.sign_count
        legs = [Leg(d_s, grid.d[first // S], resolve_signs(s_s, grid.signs[first % S]), ())]
        owner = [(-1, first)]
        for a, b, kind in edges:
            parts = grid.edge_legs(a, b, kind)
            legs += parts
            owner += [(a, b)] * len(parts)
        legs.append(Leg(grid.d[last // S], d_g, resolve_signs(grid.signs[last % S], s_g), ()))
        owner.append((last, -1))
        cleared, bounds = certify_legs(chart, linkage, start, goal, obstacles, sampling, legs)
        if isinstance(cleared, PathError):
            at = int(getattr(cleared, "sample", 0))
            leg = int(np.clip(np.searchsorted(bounds, at, side="right") - 1, 0, len(legs) - 1))
            a, b = owner[leg]
            if a < 0 or b < 0:  # a join failed: drop that node from the ends
                starts, goals = starts[starts != b], goals[goals != a]
            else:
                blocked.add((a, b))
            continue
        return GridAnswer(cleared, used, r, cell_width, True, time.perf_counter() - began)
    return GridAnswer(None, used, r, cell_width, False, time.perf_counter() - began)
