"""Clearance from obstacles in the refiner (obstacles.md section 5): the lines the clearance rows
keep the knots' links behind, chosen at the current knots, and how the slack between knots grows.

For each interior knot, each moving link and its `slots` nearest obstacles within reach, the
closest points of link and obstacle (both convex) give a unit normal `a` from obstacle to link.
The obstacle lies wholly on its side of the line through its closest point `o` normal to `a`, so
a link whose two ends keep `a . p >= a . o + margin + slack` keeps at least `margin + slack` from
it: a smooth row, linear in the joint positions (TrajOpt's convexified collision constraint, with
the separating line fixed per solve). The rows are added lazily, as the margins are: the first
solve has none, and only when its dense samples cannot be certified clear do the next solves
keep them. The slack covers the motion between knots: it starts at
`SLACK_SHARE` of each link's travel bound `D_i / 2` over the adjacent knot steps (the dense
samples between knots follow the chord), at most the clearance the knots have where the lines
are chosen (more would make the rows infeasible where the input squeezes between obstacles),
and where a dense sample still cannot be certified the knots around it get `TIGHTEN` times more.
Rows are chosen again at each solve's knots (an SQP).
Every dense sample of an answer is certified by `planner.check_clearance`; otherwise the refiner
falls back to its input path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import planner
from planner.obstacles import CollisionError, closest_points, half_travel

__all__ = ["ClearRows", "Clearing"]

#: The most obstacles per link and knot with a row (the nearest ones).
SLOTS_MAX = 2
#: A pair gets a row when the obstacle is within the margin, the slack and this share of the
#: chain's total length of the link.
ACTIVE_SHARE = 0.1
#: The first solve's slack, as a share of each link's travel bound between knots.
SLACK_SHARE = 0.5
#: Knots around a dense sample that could not be certified get this many times more slack.
TIGHTEN = 2.0


@dataclass(frozen=True)
class ClearRows:
    """The clearance rows of one solve: `slots`, the lines' unit `normals (slots, 2, n-1, N-2, 2)`
    (slot, link end, link 1..n-1, interior knot, x/y; 0 where unused) and their bounds `lo
    (slots, 2, n-1, N-2)` (-inf where unused)."""

    slots: int
    normals: np.ndarray
    lo: np.ndarray


def _half_travel(lengths: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """`(N-2, n-1)`: each moving link's travel bound `D_i / 2` over the larger of the two knot
    steps around each interior knot (obstacles.md section 2)."""
    half = half_travel(np.abs(np.diff(knots, axis=0)) * lengths)
    return np.maximum(half[:-1], half[1:])


class Clearing:
    """The clearance rows of a refinement among `obstacles` (in the units of `lengths`), solve by
    solve: `rows(knots)` for the current knots, `check(dense)` certifies a dense path (its
    `Clearance`, or None after widening the slack where it failed)."""

    def __init__(self, lengths: np.ndarray, obstacles: planner.Obstacles, max_step: float) -> None:
        self.linkage = planner.Linkage(lengths)
        self.total = self.linkage.total
        self.unit = planner.Linkage(self.linkage.lengths / self.total)
        self.obstacles, self.scaled = obstacles, obstacles.scaled(self.total)
        self.max_step = max_step
        self.share: np.ndarray | None = None  # (N-2, n-1): each knot's slack as a share of its travel bound
        self.knots: np.ndarray | None = None
        self.failure = ""
        self.needed = False  # whether solves keep clearance rows: after a dense path that was not clear
        self.fresh = True  # whether no solve has kept them yet: their lines are then chosen at the (clear) input

    @property
    def slots(self) -> int:
        return min(SLOTS_MAX, len(self.obstacles))

    def rows(self, knots: np.ndarray) -> ClearRows:
        """The rows for knots `(N, n)` (normalised lengths), lines through their closest points."""
        self.knots = knots
        self.fresh = False
        inner = knots[1:-1]
        m, n = inner.shape
        if self.share is None or self.share.shape != (m, n - 1):
            self.share = np.full((m, n - 1), SLACK_SHARE)
        slack = self.share * _half_travel(self.unit.lengths, knots)
        margin = self.scaled.margin
        pairs = [closest_points(self.unit, inner, o) for o in self.scaled.items]
        dist = np.stack([d[:, 1:] for d, _, _ in pairs])  # (J, m, n-1)
        nearest = np.argsort(dist, axis=0)[: self.slots]
        normals = np.zeros((self.slots, 2, n - 1, m, 2))
        lo = np.full((self.slots, 2, n - 1, m), -np.inf)
        k_idx, i_idx = np.meshgrid(np.arange(m), np.arange(n - 1), indexing="ij")
        on_link = np.stack([a[:, 1:] for _, a, _ in pairs])  # (J, m, n-1, 2)
        on_obstacle = np.stack([b[:, 1:] for _, _, b in pairs])
        for s in range(self.slots):
            j = nearest[s]
            d = dist[j, k_idx, i_idx]
            q, o = on_link[j, k_idx, i_idx], on_obstacle[j, k_idx, i_idx]
            gap = q - o
            size = np.hypot(gap[..., 0], gap[..., 1])
            a = np.where(size[..., None] > 0, gap / np.maximum(size, 1e-300)[..., None], 0.0)
            active = (size > 0) & (d < margin + slack + ACTIVE_SHARE)
            # no more slack than the knots have: rows the linearisation point breaks can make the
            # problem infeasible where the input squeezes between obstacles
            room = np.minimum(slack, np.maximum(d - margin, 0.0))
            bound = np.einsum("kix,kix->ki", a, o) + margin + room
            for e in (0, 1):
                normals[s, e] = np.where(active[..., None], a, 0.0).transpose(1, 0, 2)
                lo[s, e] = np.where(active, bound, -np.inf).T
        # link 1 starts at the base's far end and link n-1 ends at joint 0: both fixed, no row
        normals[:, 0, 0], lo[:, 0, 0] = 0.0, -np.inf
        normals[:, 1, -1], lo[:, 1, -1] = 0.0, -np.inf
        return ClearRows(self.slots, normals, lo)

    def check(self, dense: np.ndarray) -> planner.Clearance | None:
        """The certified clearance of `dense (K, n)`, or None (with `failure` saying why) after
        giving the knots around the first sample it could not certify `TIGHTEN` times the slack."""
        try:
            return planner.check_clearance(self.linkage, dense, self.obstacles, self.max_step)
        except CollisionError as exc:
            self.failure = str(exc)
            if not self.needed:
                self.needed = self.fresh = True
                return None
            if self.knots is not None and self.share is not None:
                inner = self.knots[1:-1]
                k = int(np.argmin(np.abs(planner.wrap(inner - dense[min(exc.sample, dense.shape[0] - 1)])).max(axis=1)))
                near = slice(max(0, k - 1), k + 2)
                self.share[near] *= TIGHTEN
            return None
