"""The paper's strategy (section 3.2): accordion-moves that fuse links one at a time.

The longest unit is the base; its neighbour is brought to its goal orientation relative to the
base (one diagonal moved to its goal value, through its degenerate face if its sign must
change) while the rest comply along a straight line in D; the pair is fused. Repeated until a
connected four-bar (finished by the four-bar move) or two components (finished by the torus
move). Before a fusion that would leave current and goal in different components of the
reduced linkage, the frozen sign is flipped first (the special accordion-move).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from planner.errors import ConstructionError

from ._torus import sample_torus
from .chart import MIN_DIAGONAL, Chart, Coordinates, build_point, faces, nearest_pick, reach
from .flips import FOLD_FLOOR, Leg, flip_legs, resolve_signs, sample_legs
from .moves import MoveKind, Piece
from .sampling import Sampling
from .topology import classify


@dataclass
class _Units:
    """Rigid groups of links in loop order; shapes are the goal's (fused at goal angles).

    members: link indices of each unit; offsets `(n,)`: link angle minus its unit's direction;
    lengths `(m,)`: end-to-end length of each unit.
    """

    members: list[np.ndarray]
    offsets: np.ndarray
    lengths: np.ndarray

    @property
    def m(self) -> int:
        return len(self.members)

    def unit_of_link(self, n: int) -> np.ndarray:
        out = np.empty(n, dtype=int)
        for u, mem in enumerate(self.members):
            out[mem] = u
        return out

    def chart(self, link_lengths: np.ndarray, order: np.ndarray, base_angle: float) -> Chart:
        position = np.empty(self.m, dtype=int)
        position[order] = np.arange(self.m)
        return Chart(link_lengths, self.lengths[order], position[self.unit_of_link(link_lengths.size)],
                     self.offsets, base_angle)

    def fuse(self, b: int, a: int, link_lengths: np.ndarray, goal: np.ndarray) -> _Units:
        """Units with `b` and `a` (neighbours) merged at their goal shape."""
        mem = np.concatenate([self.members[b], self.members[a]])
        vec = link_lengths[mem] @ np.stack([np.cos(goal[mem]), np.sin(goal[mem])], axis=1)
        offsets = self.offsets.copy()
        offsets[mem] = goal[mem] - np.arctan2(vec[1], vec[0])
        keep = min(a, b)
        members = [mem if u == keep else self.members[u] for u in range(self.m) if u != max(a, b)]
        lengths = np.array([np.hypot(*vec) if u == keep else self.lengths[u]
                            for u in range(self.m) if u != max(a, b)])
        return _Units(members, offsets, lengths)


def _orders(m: int, b: int, a: int, rng: np.random.Generator) -> Iterator[np.ndarray]:
    """Orders `[b, a, rest...]`: the rest in loop order first, then shuffled."""
    step = 1 if a == (b + 1) % m else -1
    rest = np.array([(a + step * k) % m for k in range(1, m - 1)], dtype=int)
    yield np.concatenate([[b, a], rest])
    for _ in range(4):
        yield np.concatenate([[b, a], rng.permutation(rest)])


def _fold_values(L: np.ndarray) -> list[float]:
    """Diagonals at which the base pair is straight (sign flip) that the rest can close."""
    lo, hi = reach(L[2:])
    floor = FOLD_FLOOR * float(L.sum())
    return [float(v) for v in (L[0] + L[1], abs(L[0] - L[1])) if lo <= v <= hi and v >= floor]


def _degenerates(fused: float, L: np.ndarray) -> bool:
    """Whether fusing the first two units of `L` at chord `fused` leaves a linkage with no room
    to move (degenerate or empty within the topology's tolerance: the rest straight at the goal,
    which non-generic lengths, a pair summing to half the total, make likely)."""
    return classify(np.concatenate([[fused], L[2:]])).kind in ("degenerate", "empty")


def _sample_legs(chart: Chart, legs: list[Leg], sampling: Sampling) -> np.ndarray:
    return sample_legs(chart, legs, sampling)[0]


def _four_bar(units: _Units, lengths, x, goal, base, sampling: Sampling) -> Piece:
    b = int(np.argmax(units.lengths))
    rng = np.random.default_rng(4)
    for order in [np.roll(np.arange(4), -b)] + [rng.permutation(4) for _ in range(8)]:
        chart = units.chart(lengths, order, base)
        coords = chart.usable_coordinates(x, goal)
        if coords is not None:
            legs = flip_legs(chart, coords)
            return Piece(_sample_legs(chart, legs, sampling), MoveKind.FOUR_BAR, tuple(range(lengths.size)))
    raise ConstructionError("four-bar move: every order has a vanishing diagonal at start or goal")


def paper_pieces(lengths: np.ndarray, start: np.ndarray, goal: np.ndarray, sampling: Sampling) -> list[Piece]:
    """Pieces from `start` to `goal` (exactly closed, same base angle), connected C-space."""
    n = lengths.size
    base = float(start[0])
    units = _Units([np.array([j]) for j in range(n)], np.zeros(n), lengths.copy())
    x = start
    pieces: list[Piece] = []
    rng = np.random.default_rng(7)
    while True:
        m = units.m
        topo = classify(units.lengths)
        if topo.kind == "two_components":
            rows = sample_torus(units.chart(lengths, np.arange(m), base), topo.long_links, x, goal, sampling)
            pieces.append(Piece(rows, MoveKind.TORUS, tuple(range(n))))
            return pieces
        if topo.kind in ("empty", "degenerate") or m < 4:
            raise ConstructionError(f"reduced linkage of {m} units is {topo.kind}")
        if m == 4:
            pieces.append(_four_bar(units, lengths, x, goal, base, sampling))
            return pieces
        b = int(np.argmax(units.lengths))
        found: tuple[np.ndarray, Chart, Coordinates, list[float]] | None = None
        for a in ((b + 1) % m, (b - 1) % m):
            for order in _orders(m, b, a, rng):
                chart = units.chart(lengths, order, base)
                coords = chart.usable_coordinates(x, goal)
                if (coords is not None and coords.d_g[1] >= MIN_DIAGONAL * chart.total
                        and not _degenerates(coords.d_g[1], chart.unit_lengths)):
                    folds = _fold_values(chart.unit_lengths)
                    if coords.s_x[0] * coords.s_g[0] >= 0 or folds:
                        found = order, chart, coords, folds
                        break
            if found:
                break
        if found is None:
            raise ConstructionError(
                "accordion-move: in every order tried a diagonal vanishes at the current or goal "
                "configuration, or the pair can pass its straight position only through one"
            )
        order, chart, coords, folds = found
        d_x, s_x, d_g, s_g = coords.d_x, coords.s_x, coords.d_g, coords.s_g
        L = chart.unit_lengths
        floor = FOLD_FLOOR * chart.total
        sigma = resolve_signs(s_x, s_g)
        here = d_x
        # special accordion-move: a sign that the fusion would freeze must match the goal first
        reduced = np.concatenate([[d_g[1]], L[2:]])
        if classify(reduced).kind == "two_components":
            width_red, _, _ = faces(reduced, 0.0)
            frozen = np.flatnonzero(width_red < 0) + 1
            wrong = [int(t) for t in frozen if s_x[t] * s_g[t] < 0]
            if wrong:
                t = wrong[0]
                width, fx, fy = faces(L, floor)
                if width[t] < 0:
                    raise ConstructionError(f"special accordion-move: face of triangle {t} is empty")
                point = build_point(L, nearest_pick(here), anchors={t: float(fx[t]), t + 1: float(fy[t])}, floor=floor)
                leg = Leg(here, point, sigma.copy(), (t,))
                pieces.append(Piece(_sample_legs(chart, [leg], sampling), MoveKind.SPECIAL_ACCORDION,
                                    tuple(sorted(units.members[int(order[t + 1])].tolist()))))
                sigma[t] = s_g[t]
                here = point
        legs: list[Leg] = []
        if s_g[0] != 0 and sigma[0] != s_g[0]:
            point = build_point(L, nearest_pick(here), anchors={1: float(folds[0])}, floor=floor)
            legs.append(Leg(here, point, sigma.copy(), (0,)))
            sigma[0] = s_g[0]
            here = point
        end = build_point(L, nearest_pick(here), anchors={1: float(d_g[1])}, floor=floor)
        legs.append(Leg(here, end, sigma.copy(), ()))
        samples = _sample_legs(chart, legs, sampling)
        ub, ua = int(order[0]), int(order[1])
        pieces.append(Piece(samples, MoveKind.ACCORDION,
                            tuple(sorted(np.concatenate([units.members[ub], units.members[ua]]).tolist()))))
        x = samples[-1]
        units = units.fuse(ub, ua, lengths, goal)

