"""Planning a linkage driven by one input along its circuits (linkages.md section 4).

A configuration is the input's value and a sign vector (one sign per two-solution step). Start
and goal are located on their arcs; on different circuits there is no motion (`exists: false`,
with the circuits as the certificate); on the same circuit the motion follows the arcs through
the dead points that join them, the shorter way by the summed joint motion. A driven goal moves
the input monotonically along the start's branch, or is refused naming the dead point that ends it.

Every sample is exact (the constructions at its input value and signs). Between samples no
coordinate moves more than `max_step` (lengths: `max_step` times the longest link), and the signs
change only at a dead or change point, where the two configurations coincide.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.errors import ConfigurationError, ConstructionError
from planner.mechanism.errors import DriveError

from .circuits import Arc, Circuits, End
from .construct import Construction
from .sampling import Leg, LegSampler, join

__all__ = ["Configuration", "LinkagePlan", "drive_one_input", "junction", "plan_one_input"]


@dataclass(frozen=True)
class Configuration:
    """An assembly: the first input's value `u` (radians or length), its sign vector `signs`
    `(m,)`, and every input's value `values` `(a,)` (radians or lengths)."""

    u: float
    signs: tuple[int, ...]
    values: tuple[float, ...] = ()


@dataclass(frozen=True)
class LinkagePlan:
    """A plan's answer. `exists` (None: the grid over two or more inputs holds no path); `path`
    `(K, c)` coordinates (`coordinate_names`); `points` `(K, P, 2)` every point (joints first);
    `signs` `(K, m)` each sample's sign vector; `circuit` `{"start", "goal", "count"}` (one input);
    `dead_points` / `change_points`: `{"sample", "root"}` for every one the path passes (root: the
    index into the circuits' roots; over the grid `{"sample", "step", "joint", "links", "values"}`);
    `reason` without a path; `stats`: samples, segments (over the grid also `searched`);
    `clearance`: among obstacles, the path's certified `clearance.LinkageClearance`."""

    exists: bool | None
    path: np.ndarray | None
    points: np.ndarray | None
    signs: np.ndarray | None
    circuit: dict
    dead_points: list[dict] = field(default_factory=list)
    change_points: list[dict] = field(default_factory=list)
    reason: str | None = None
    stats: dict = field(default_factory=dict)
    clearance: Any = None


def _end_segment(arc: Arc, side: int, u: float, circuits: Circuits, toward_end: bool) -> Leg:
    """The segment of `arc` between `u` and its end `side` (0: lo, 1: hi), from `u` when `toward_end`."""
    assert arc.ends is not None
    end = arc.ends[side]
    flat = circuits.roots[end.root].step if end.kind == "dead" else -1
    value = arc.lo if side == 0 else arc.hi
    if toward_end:
        return Leg(arc.signs, (u,), (value,), -1, flat)
    return Leg(arc.signs, (value,), (u,), flat, -1)


def _whole(arc: Arc, circuits: Circuits, forward: bool) -> Leg:
    assert arc.ends is not None
    f0 = circuits.roots[arc.ends[0].root].step if arc.ends[0].kind == "dead" else -1
    f1 = circuits.roots[arc.ends[1].root].step if arc.ends[1].kind == "dead" else -1
    return Leg(arc.signs, (arc.lo,), (arc.hi,), f0, f1) if forward else Leg(arc.signs, (arc.hi,), (arc.lo,), f1, f0)


def _meets(circuits: Circuits, a: Arc, end_a: End, b: Arc) -> bool:
    """Whether arc `b` continues arc `a` through `a`'s end `end_a` (a dead or change point)."""
    if end_a.root < 0 or b.ends is None:
        return False
    root = circuits.roots[end_a.root]
    flat = {root.step} if root.kind == "dead" else set(root.steps)
    return any(e.root == end_a.root for e in b.ends) and b.id != a.id and \
        all(x == y for j, (x, y) in enumerate(zip(a.signs, b.signs)) if j not in flat)


def plan_one_input(construction: Construction, circuits: Circuits, start: Configuration, goal: Configuration,
                   max_step: float, max_samples: int | None = None) -> LinkagePlan:
    """The motion from `start` to `goal` along their circuit, or `exists: false` when their circuits
    differ (ConfigurationError-free: both must be assemblies, see `locate`)."""
    arc_s, arc_g = locate(circuits, start, "start"), locate(circuits, goal, "goal")
    circuit = {"start": arc_s.circuit, "goal": arc_g.circuit, "count": circuits.count}
    if arc_s.circuit != arc_g.circuit:
        return LinkagePlan(False, None, None, None, circuit,
                           reason=f"start and goal lie on different circuits ({arc_s.circuit} and {arc_g.circuit} of "
                                  f"{circuits.count}): no motion joins them without taking the linkage apart")
    sampler = LegSampler(construction, max_step, max_samples)
    us, ug = _lifted(circuits, arc_s, start.u), _lifted(circuits, arc_g, goal.u)
    segments = _route(circuits, sampler, arc_s, us, arc_g, ug)
    return _assemble(construction, circuits, sampler, segments, circuit)


def _lifted(circuits: Circuits, arc: Arc, u: float) -> float:
    if arc.full_turn:
        return u
    v = circuits.lift(arc, u)
    assert v is not None
    return v


def locate(circuits: Circuits, conf: Configuration, name: str) -> Arc:
    arc = circuits.locate(conf.u, np.array(conf.signs))
    if arc is None:
        raise ConfigurationError(f"`{name}` is no assembly of the linkage: its signs {list(conf.signs)} have no branch "
                                 f"at input value {conf.u:.9g}", name)
    return arc


def _route(circuits: Circuits, sampler: LegSampler, arc_s: Arc, us: float, arc_g: Arc, ug: float) -> list[Leg]:
    """The cheapest sequence of segments from `(arc_s, us)` to `(arc_g, ug)` (Dijkstra over arc ends)."""
    candidates: list[tuple[float, list[Leg]]] = []
    if arc_s.id == arc_g.id:
        if arc_s.full_turn:
            period = circuits.period
            fwd = ug + period * np.ceil((us - ug) / period) if ug != us else us
            back = fwd - period if fwd != us else us
            for target in {fwd, back}:
                seg = Leg(arc_s.signs, (us,), (target,))
                candidates.append((sampler.motion(seg), [seg]))
        else:
            seg = Leg(arc_s.signs, (us,), (ug,))
            candidates.append((sampler.motion(seg), [seg]))
    if not arc_s.full_turn:
        best = _dijkstra(circuits, sampler, arc_s, us, arc_g, ug)
        if best is not None:
            candidates.append(best)
    if not candidates:
        raise ConstructionError("start and goal share a circuit but no sequence of arcs joins them")
    return min(candidates, key=lambda c: c[0])[1]


def _dijkstra(circuits: Circuits, sampler: LegSampler, arc_s: Arc, us: float, arc_g: Arc, ug: float):
    arcs = circuits.arcs_of(arc_s.circuit)
    # nodes: (arc id, side); start leaves arc_s by either side, goal is entered from either side of arc_g
    dist: dict[tuple[int, int], float] = {}
    prev: dict[tuple[int, int], tuple[tuple[int, int] | None, list[Leg]]] = {}
    heap: list[tuple[float, tuple[int, int]]] = []
    for side in (0, 1):
        if arc_s.ends[side].kind == "limit":  # type: ignore[index]
            continue
        seg = _end_segment(arc_s, side, us, circuits, True)
        cost = sampler.motion(seg)
        node = (arc_s.id, side)
        if cost < dist.get(node, np.inf):
            dist[node] = cost
            prev[node] = (None, [seg])
            heapq.heappush(heap, (cost, node))
    best: tuple[float, list[Leg]] | None = None
    by_id = {a.id: a for a in arcs}
    while heap:
        cost, node = heapq.heappop(heap)
        if cost > dist.get(node, np.inf):
            continue
        arc = by_id[node[0]]
        end = arc.ends[node[1]]  # type: ignore[index]
        for nxt in arcs:
            if not _meets(circuits, arc, end, nxt):
                continue
            side_in = next(s for s in (0, 1) if nxt.ends[s].root == end.root)  # type: ignore[index]
            if nxt.id == arc_g.id:
                seg = _end_segment(nxt, side_in, ug, circuits, False)
                total = cost + sampler.motion(seg)
                if best is None or total < best[0]:
                    best = (total, _path(prev, node) + [seg])
            seg = _whole(nxt, circuits, side_in == 0)
            if nxt.ends[1 - side_in].kind == "limit":  # type: ignore[index]
                continue
            total = cost + sampler.motion(seg)
            out = (nxt.id, 1 - side_in)
            if total < dist.get(out, np.inf):
                dist[out] = total
                prev[out] = (node, [seg])
                heapq.heappush(heap, (total, out))
    return best


def _path(prev: dict, node) -> list[Leg]:
    out: list[Leg] = []
    while node is not None:
        before, segs = prev[node]
        out = segs + out
        node = before
    return out


def _assemble(construction: Construction, circuits: Circuits, sampler: LegSampler, segments: list[Leg],
              circuit: dict) -> LinkagePlan:
    """The segments' samples joined (a dead point's sample once), the dead and change points passed."""
    Q, X, signs, starts = join(sampler, segments)
    dead: list[dict] = []
    change: list[dict] = []
    for i in range(1, len(segments)):
        root = junction(circuits, segments[i - 1], segments[i])
        (dead if circuits.roots[root].kind == "dead" else change).append({"sample": starts[i], "root": root})
    return LinkagePlan(True, Q, X, signs, circuit, dead, change, stats={"samples": int(Q.shape[0]), "segments": len(segments)})


def junction(circuits: Circuits, a: Leg, b: Leg) -> int:
    """The root (dead or change point) where segment `a` ends and `b` begins."""
    end = a.p1[0]
    for k, r in enumerate(circuits.roots):
        if r.lo - 1e-12 <= end <= r.hi + 1e-12 or abs(r.value - end) <= 1e-12 or \
                (circuits.periodic and abs(abs(r.value - end) - circuits.period) <= 1e-9):
            if r.kind == "change" or (a.flat1 == r.step and b.flat0 == r.step):
                return k
    raise ConstructionError(f"no dead or change point joins the arcs at input {end:.9g}")


def drive_one_input(construction: Construction, circuits: Circuits, start: Configuration, target: float,
                    max_step: float, max_samples: int | None = None, describe=None) -> LinkagePlan:
    """The input driven from `start` to `target` monotonically along the start's branch; a
    DriveError naming the dead point (or the limit) that ends the branch first, saying whether
    the target lies beyond it on the same circuit (`describe(root)` words a root)."""
    arc = locate(circuits, start, "start")
    circuit = {"start": arc.circuit, "goal": arc.circuit, "count": circuits.count}
    us = _lifted(circuits, arc, start.u)
    sampler = LegSampler(construction, max_step, max_samples)
    if arc.full_turn:
        period = circuits.period
        d = (target - us + period / 2) % period - period / 2
        seg = Leg(arc.signs, (us,), (us + d,))
        return _assemble(construction, circuits, sampler, [seg], circuit)
    lifted = circuits.lift(arc, target)
    if lifted is not None:
        return _assemble(construction, circuits, sampler, [Leg(arc.signs, (us,), (lifted,))], circuit)
    if circuits.periodic:
        d = (target - us + circuits.period / 2) % circuits.period - circuits.period / 2
        side = 1 if d > 0 else 0
    else:
        side = 1 if target > arc.hi else 0
    end = arc.ends[side]  # type: ignore[index]
    beyond = any(circuits.holds(a, target) for a in circuits.arcs_of(arc.circuit))
    where = "on the same circuit" if beyond else "on no branch of the start's circuit"
    if end.kind == "limit":
        raise DriveError(f"the input cannot reach {target:.9g} monotonically: its branch ends at its limit "
                         f"{end.value:.9g} first (the goal lies {where})", "goal")
    words = describe(end.root) if describe is not None else f"step {circuits.roots[end.root].step}"
    through = "beyond it: the motion must pass the dead point, where the input turns back" if beyond else where
    raise DriveError(f"the input cannot reach {target:.9g} monotonically: the start's branch ends first at the dead "
                     f"point {words}; the goal lies {through}", "goal")
