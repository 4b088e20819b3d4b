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

import numpy as np

from planner.contract import STEP_RTOL
from planner.errors import ConstructionError, WorkLimitError
from planner.mechanism.errors import DriveError

from .circuits import Arc, Circuits, End
from .construct import Construction

__all__ = ["Configuration", "LinkagePlan", "coordinate_names", "coordinates", "plan_one_input", "drive_one_input"]

#: Rounds of halving the input's steps where a coordinate still moves more than `max_step`.
MAX_REFINE_ROUNDS = 80
#: Steps of the coarse pass that sizes a segment's sampling.
COARSE = 32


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
    `reason` without a path; `stats`: samples, segments (over the grid also `searched`)."""

    exists: bool | None
    path: np.ndarray | None
    points: np.ndarray | None
    signs: np.ndarray | None
    circuit: dict
    dead_points: list[dict] = field(default_factory=list)
    change_points: list[dict] = field(default_factory=list)
    reason: str | None = None
    stats: dict = field(default_factory=dict)


def coordinate_names(construction: Construction) -> list[str]:
    """The coordinates of a path: every input (its name), every link's absolute angle
    (`<link>.angle`), every slider's coordinate (`<joint>.s`)."""
    L = construction.linkage
    return [i.name for i in L.inputs] + [f"{lk.name}.angle" for lk in L.links] + \
        [f"{j.name}.s" for j in L.joints if j.slider]


def angle_columns(construction: Construction) -> np.ndarray:
    """Which coordinates are angles `(c,)` bool (the rest are lengths)."""
    L = construction.linkage
    return np.array([i.kind == "crank" for i in L.inputs] + [True] * len(L.links) + [False] * sum(j.slider for j in L.joints))


def coordinates(construction: Construction, u: np.ndarray, X: np.ndarray) -> np.ndarray:
    """The coordinates `(K, c)` at input values `u` `(K, a)` and points `X` `(K, P, 2)`: the inputs
    as given, link angles wrapped to (-pi, pi] (unwrap along a path), slider coordinates."""
    L = construction.linkage
    cols = [np.asarray(u, dtype=float).reshape(X.shape[0], -1)]
    angles = np.empty((X.shape[0], len(L.links)))
    for c, lk in enumerate(L.links):
        a, b = construction.angle_points(lk.name)
        v = X[:, b] - X[:, a]
        angles[:, c] = np.arctan2(v[:, 1], v[:, 0])
    cols.append(angles)
    sliders = [j.name for j in L.joints if j.slider]
    if sliders:
        cols.append(np.column_stack([L.slider_coordinate(name, X) for name in sliders]))
    return np.column_stack(cols)


def _unit_scale(construction: Construction) -> np.ndarray:
    """Per coordinate, what `max_step` is measured in: 1 for angles, the longest link for lengths."""
    longest = construction.longest
    return np.where(angle_columns(construction), 1.0, longest)


def _steps(Q: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Each step's largest coordinate change `(K - 1,)` in units of `max_step` (angles wrapped)."""
    d = np.diff(Q, axis=0)
    d = np.where(scale == 1.0, np.angle(np.exp(1j * d)), d) / scale
    return np.abs(d).max(axis=1) if d.size else np.zeros(0)


@dataclass(frozen=True)
class _Segment:
    """A stretch of one arc: input from `u0` to `u1` with sign vector `signs`; `flat0` / `flat1`
    the signed step held in line at an end (a dead point there), -1 for none."""

    signs: tuple[int, ...]
    u0: float
    u1: float
    flat0: int = -1
    flat1: int = -1


class _Sampler:
    """Samples segments, each step within `max_step`; their summed motion from a coarse pass."""

    def __init__(self, construction: Construction, max_step: float, max_samples: int | None) -> None:
        self.c = construction
        self.max_step = max_step
        self.max_samples = max_samples
        self.scale = _unit_scale(construction)
        self.du0 = max_step * (1.0 if construction.linkage.inputs[0].kind == "crank" else construction.longest)
        self.memo: dict[_Segment, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.coarse: dict[_Segment, np.ndarray] = {}

    def sample(self, seg: _Segment) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Input values `(K,)`, points `(K, P, 2)`, coordinates `(K, c)` along `seg`."""
        if seg in self.memo:
            return self.memo[seg]
        ratio = float(_steps(self._coarse(seg), self.scale).max(initial=0.0)) / self.max_step
        n = max(int(np.ceil(abs(seg.u1 - seg.u0) / self.du0)), int(np.ceil(COARSE * ratio * 1.05)), 1)
        if self.max_samples is not None and n + 1 > self.max_samples:
            raise WorkLimitError(f"the path needs more than max_samples = {self.max_samples} samples", "max_samples")
        U = _graded(seg, np.linspace(0.0, 1.0, n + 1))
        X, Q = self._at(seg, U)
        for _ in range(MAX_REFINE_ROUNDS):
            big = _steps(Q, self.scale) > self.max_step * (1.0 - STEP_RTOL)
            if not big.any():
                break
            if self.max_samples is not None and U.size + big.sum() > self.max_samples:
                raise WorkLimitError(f"the path needs more than max_samples = {self.max_samples} samples", "max_samples")
            mids = 0.5 * (U[:-1][big] + U[1:][big])
            Xm, Qm = self._at(seg, mids, ends=False)
            where = np.flatnonzero(big) + 1
            U = np.insert(U, where, mids)
            X = np.insert(X, where, Xm, axis=0)
            Q = np.insert(Q, where, Qm, axis=0)
        else:
            raise ConstructionError(f"sampling the arc from {seg.u0:.9g} to {seg.u1:.9g} did not bring its steps within "
                                    f"max_step = {self.max_step}")
        self.memo[seg] = (U, X, Q)
        return U, X, Q

    def _at(self, seg: _Segment, U: np.ndarray, ends: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Points and coordinates at input values `U` of `seg`; with `ends`, `U` runs from `seg.u0`
        to `seg.u1`, and an end at a dead point is placed with its step in line."""
        sg = np.array(seg.signs, dtype=float)
        keep = None
        if ends and (seg.flat0 >= 0 or seg.flat1 >= 0):
            keep = np.ones((U.size, sg.size))
            if seg.flat0 >= 0:
                keep[0, seg.flat0] = 0.0
            if seg.flat1 >= 0:
                keep[-1, seg.flat1] = 0.0
        X, _ = self.c.positions(U[:, None], sg, keep=keep)
        return X, coordinates(self.c, U[:, None], X)

    def _coarse(self, seg: _Segment) -> np.ndarray:
        """The coordinates `(COARSE + 1, c)` at the coarse pass's samples of `seg` (memoised)."""
        if seg not in self.coarse:
            self.coarse[seg] = self._at(seg, _graded(seg, np.linspace(0.0, 1.0, COARSE + 1)))[1]
        return self.coarse[seg]

    def motion(self, seg: _Segment) -> float:
        """The segment's summed joint motion (every coordinate's travel, lengths in longest links),
        from the coarse pass (graded toward dead points, where the motion is fastest)."""
        d = np.diff(self._coarse(seg), axis=0)
        d = np.where(self.scale == 1.0, np.angle(np.exp(1j * d)), d) / self.scale
        return float(np.abs(d).sum())


def _graded(seg: _Segment, t: np.ndarray) -> np.ndarray:
    """Input values along `seg` at parameters `t` in [0, 1], graded quadratically toward an end at a
    dead point (where the coordinates move like the square root of the input's distance to it), so
    that uniform steps in `t` are about uniform steps in the coordinates."""
    a, b = seg.u0, seg.u1
    if seg.flat0 >= 0 and seg.flat1 >= 0:
        w = t * t * (3.0 - 2.0 * t)
    elif seg.flat1 >= 0:
        w = 1.0 - (1.0 - t) ** 2
    elif seg.flat0 >= 0:
        w = t * t
    else:
        w = t
    u = a + (b - a) * w
    u[0], u[-1] = a, b
    return u


def _end_segment(arc: Arc, side: int, u: float, circuits: Circuits, toward_end: bool) -> _Segment:
    """The segment of `arc` between `u` and its end `side` (0: lo, 1: hi), from `u` when `toward_end`."""
    assert arc.ends is not None
    end = arc.ends[side]
    flat = circuits.roots[end.root].step if end.kind == "dead" else -1
    value = arc.lo if side == 0 else arc.hi
    if toward_end:
        return _Segment(arc.signs, u, value, -1, flat)
    return _Segment(arc.signs, value, u, flat, -1)


def _whole(arc: Arc, circuits: Circuits, forward: bool) -> _Segment:
    assert arc.ends is not None
    f0 = circuits.roots[arc.ends[0].root].step if arc.ends[0].kind == "dead" else -1
    f1 = circuits.roots[arc.ends[1].root].step if arc.ends[1].kind == "dead" else -1
    return _Segment(arc.signs, arc.lo, arc.hi, f0, f1) if forward else _Segment(arc.signs, arc.hi, arc.lo, f1, f0)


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
    sampler = _Sampler(construction, max_step, max_samples)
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
        from planner.errors import ConfigurationError

        raise ConfigurationError(f"`{name}` is no assembly of the linkage: its signs {list(conf.signs)} have no branch "
                                 f"at input value {conf.u:.9g}", name)
    return arc


def _route(circuits: Circuits, sampler: _Sampler, arc_s: Arc, us: float, arc_g: Arc, ug: float) -> list[_Segment]:
    """The cheapest sequence of segments from `(arc_s, us)` to `(arc_g, ug)` (Dijkstra over arc ends)."""
    candidates: list[tuple[float, list[_Segment]]] = []
    if arc_s.id == arc_g.id:
        if arc_s.full_turn:
            period = circuits.period
            fwd = ug + period * np.ceil((us - ug) / period) if ug != us else us
            back = fwd - period if fwd != us else us
            for target in {fwd, back}:
                seg = _Segment(arc_s.signs, us, target)
                candidates.append((sampler.motion(seg), [seg]))
        else:
            seg = _Segment(arc_s.signs, us, ug)
            candidates.append((sampler.motion(seg), [seg]))
    if not arc_s.full_turn:
        best = _dijkstra(circuits, sampler, arc_s, us, arc_g, ug)
        if best is not None:
            candidates.append(best)
    if not candidates:
        raise ConstructionError("start and goal share a circuit but no sequence of arcs joins them")
    return min(candidates, key=lambda c: c[0])[1]


def _dijkstra(circuits: Circuits, sampler: _Sampler, arc_s: Arc, us: float, arc_g: Arc, ug: float):
    arcs = circuits.arcs_of(arc_s.circuit)
    # nodes: (arc id, side); start leaves arc_s by either side, goal is entered from either side of arc_g
    dist: dict[tuple[int, int], float] = {}
    prev: dict[tuple[int, int], tuple[tuple[int, int] | None, list[_Segment]]] = {}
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
    best: tuple[float, list[_Segment]] | None = None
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


def _path(prev: dict, node) -> list[_Segment]:
    out: list[_Segment] = []
    while node is not None:
        before, segs = prev[node]
        out = segs + out
        node = before
    return out


def _assemble(construction: Construction, circuits: Circuits, sampler: _Sampler, segments: list[_Segment],
              circuit: dict) -> LinkagePlan:
    """The segments' samples joined (a dead point's sample once), the dead and change points passed."""
    Us, Xs, signs = [], [], []
    dead: list[dict] = []
    change: list[dict] = []
    count = 0
    for i, seg in enumerate(segments):
        U, X, _ = sampler.sample(seg)
        if i > 0:
            U, X = U[1:], X[1:]
            root = _junction(circuits, segments[i - 1], seg)
            entry = {"sample": count - 1, "root": root}
            (dead if circuits.roots[root].kind == "dead" else change).append(entry)
        Us.append(U)
        Xs.append(X)
        signs.append(np.broadcast_to(np.array(seg.signs, dtype=float), (U.size, len(seg.signs))))
        count += U.size
    U = np.concatenate(Us)
    X = np.concatenate(Xs)
    Q = coordinates(construction, U[:, None], X)
    Q = np.where(angle_columns(construction), np.unwrap(Q, axis=0), Q)  # a wrapped arc's input jumps a period
    return LinkagePlan(True, Q, X, np.concatenate(signs), circuit, dead, change,
                       stats={"samples": int(U.size), "segments": len(segments)})


def _junction(circuits: Circuits, a: _Segment, b: _Segment) -> int:
    """The root (dead or change point) where segment `a` ends and `b` begins."""
    for k, r in enumerate(circuits.roots):
        if r.lo - 1e-12 <= a.u1 <= r.hi + 1e-12 or abs(r.value - a.u1) <= 1e-12 or \
                (circuits.periodic and abs(abs(r.value - a.u1) - circuits.period) <= 1e-9):
            if r.kind == "change" or (a.flat1 == r.step and b.flat0 == r.step):
                return k
    raise ConstructionError(f"no dead or change point joins the arcs at input {a.u1:.9g}")


def drive_one_input(construction: Construction, circuits: Circuits, start: Configuration, target: float,
                    max_step: float, max_samples: int | None = None, describe=None) -> LinkagePlan:
    """The input driven from `start` to `target` monotonically along the start's branch; a
    DriveError naming the dead point (or the limit) that ends the branch first, saying whether
    the target lies beyond it on the same circuit (`describe(root)` words a root)."""
    arc = locate(circuits, start, "start")
    circuit = {"start": arc.circuit, "goal": arc.circuit, "count": circuits.count}
    us = _lifted(circuits, arc, start.u)
    sampler = _Sampler(construction, max_step, max_samples)
    if arc.full_turn:
        period = circuits.period
        d = (target - us + period / 2) % period - period / 2
        seg = _Segment(arc.signs, us, us + d)
        return _assemble(construction, circuits, sampler, [seg], circuit)
    lifted = circuits.lift(arc, target)
    if lifted is not None:
        return _assemble(construction, circuits, sampler, [_Segment(arc.signs, us, lifted)], circuit)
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
