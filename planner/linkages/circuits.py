"""Circuits, branches and dead points of a linkage driven by one input, certified (linkages.md
section 3).

The input's range is cut into pieces, each certified by interval arithmetic (`interval.Box`) for
every sign vector: inside (every discriminant > 0), outside (one < 0), or holding exactly one simple
root of one discriminant (its sign changes between the piece's ends and its derivative excludes 0).
Undecided pieces are halved; one still undecided at the resolution (`DEAD_POINT_RTOL` of the range)
is a change point (a double root, or two steps flat at once), reported and never guessed. Each root
is then enclosed to that resolution, and the enclosure certified again.

Arcs (branches) are the maximal runs of inside pieces of one sign vector; at a dead point of step
k the arcs of the signs with `sigma_k = +1` and `-1` meet, and the components of that graph are the
circuits.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from planner.contract import DEAD_POINT_RTOL
from planner.errors import ConstructionError
from planner.mechanism.errors import MechanismError

from .construct import BOXES, Construction, link_diameter
from .interval import Box, mul_bounds

__all__ = ["Arc", "Circuits", "End", "Root", "circuits_of"]

#: Pieces the input's range starts cut into.
FIRST_PIECES = 128
#: Where a piece is split (not at its middle, nor the pieces at round values: a root exactly at a
#: piece's end cannot be certified inside either piece).
SPLIT = 0.5 + 0.0127
OFFSET = 0.318309886
#: Numbers in one interval array of an evaluation (`_classify_in_blocks`): with 2 bounds, a
#: derivative and a linkage's points, about 2 x 2 x 8 bytes x points x this in memory at once.
BLOCK_ELEMENTS = 1 << 16
#: Undecided pieces closer than this many resolutions are one change point.
CHANGE_GAP = 1000
#: Most pieces times sign vectors certified in one linkage's circuits (bounds the work of a
#: degenerate linkage, or of many dyads in series, whose enclosures widen down the chain).
MAX_PIECE_EVALUATIONS = 200_000


@dataclass(frozen=True)
class Root:
    """A certified root of step `step`'s discriminant (a signed step's index), for the signs
    `pattern` of the steps it depends on (`Construction.ancestors`): enclosed in `[lo, hi]` (width
    at most `DEAD_POINT_RTOL` of the input's range), `value` inside it where the float discriminant
    changes sign. `kind`: "dead" (a simple root) or "change" (a piece the certificate could not
    decide: a double root, two steps flat at once), then `steps` are every step flat there."""

    kind: str
    step: int
    pattern: tuple[int, ...]
    lo: float
    hi: float
    value: float
    steps: tuple[int, ...] = ()


@dataclass(frozen=True)
class End:
    """An arc's end: `kind` "dead" (a dead point, `root` its index), "change" (a change point,
    `root` its index), or "limit" (the input's range ends there); `value` the input there."""

    kind: str
    value: float
    root: int = -1


@dataclass(frozen=True)
class Arc:
    """A branch: sign vector `signs` `(m,)`, the input over `[lo, hi]` (for a crank that turns
    freely `hi` may pass the range's end: the arc wraps), its two ends (None for an arc that
    closes on itself after a full turn) and its `circuit`."""

    id: int
    signs: tuple[int, ...]
    lo: float
    hi: float
    ends: tuple[End, End] | None
    circuit: int

    @property
    def full_turn(self) -> bool:
        return self.ends is None


@dataclass(frozen=True, eq=False)
class Circuits:
    """The circuits of one input (`input`, its index): its range `[lo, hi]`, `periodic` for a
    crank that turns freely (period `hi - lo`), the certified `roots` (dead and change points),
    the `arcs` and the number of circuits `count`; the `pieces` certified."""

    input: int
    lo: float
    hi: float
    periodic: bool
    roots: tuple[Root, ...]
    arcs: tuple[Arc, ...]
    count: int
    pieces: int
    _motion: dict = field(default_factory=dict, repr=False)

    @property
    def period(self) -> float:
        return self.hi - self.lo

    def arcs_of(self, circuit: int) -> list[Arc]:
        return [a for a in self.arcs if a.circuit == circuit]

    def locate(self, u: float, signs: np.ndarray) -> Arc | None:
        """The arc of sign vector `signs` that holds input value `u` (None if none does)."""
        key = tuple(int(s) for s in signs)
        for arc in self.arcs:
            if arc.signs == key and self.holds(arc, u):
                return arc
        return None

    def holds(self, arc: Arc, u: float) -> bool:
        """Whether `arc` holds input value `u` (modulo the period for a crank that turns freely)."""
        if arc.full_turn:
            return True
        return self.lift(arc, u) is not None

    def lift(self, arc: Arc, u: float) -> float | None:
        """`u` as a value in `[arc.lo, arc.hi]` (shifted by periods when periodic), or None."""
        tol = 1e-12 * max(1.0, abs(self.period))
        if not self.periodic:
            return float(min(max(u, arc.lo), arc.hi)) if arc.lo - tol <= u <= arc.hi + tol else None
        k = np.floor((u - arc.lo + tol) / self.period)
        v = u - k * self.period
        return float(min(v, arc.hi)) if v <= arc.hi + tol else None

    @property
    def nbytes(self) -> int:
        return 200 * (len(self.arcs) + len(self.roots)) + 1024


def input_range(construction: Construction, index: int) -> tuple[float, float, bool]:
    """The input's range `(lo, hi, periodic)`: its limits, or for a crank that turns freely
    `[-pi, pi]`, or for a slider without limits the reach of the linkage (no assembly lies beyond)."""
    inp = construction.linkage.inputs[index]
    if inp.limits is not None:
        return inp.limits[0], inp.limits[1], False
    if inp.kind == "crank":
        return -np.pi, np.pi, True
    reach = 2.0 * sum(link_diameter(construction.linkage, lk.name) for lk in construction.linkage.links) + construction.linkage.size
    return -reach, reach, False


def all_signs(m: int) -> np.ndarray:
    """Every sign vector `(2^m, m)` of +-1."""
    if m == 0:
        return np.zeros((1, 0))
    bits = (np.arange(2 ** m)[:, None] >> np.arange(m)[None, :]) & 1
    return np.where(bits == 1, -1.0, 1.0)


def circuits_of(construction: Construction, index: int = 0) -> Circuits:
    """The certified circuits of input `index` (the linkage's only input): with plain enclosures,
    and where they cannot be certified within the work bound (a chain of dyads in series, whose
    enclosures widen down the chain), again with every step's enclosure centred."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # unbounded enclosures are infinite on purpose
        try:
            return _circuits(construction, index, False)
        except _OverBound:
            try:
                return _circuits(construction, index, True)
            except _OverBound as exc:
                raise MechanismError(str(exc), "mechanism") from None


class _OverBound(Exception):
    """The circuits' certificates passed the work bound."""


def _circuits(construction: Construction, index: int, centred: bool) -> Circuits:
    lo, hi, periodic = input_range(construction, index)
    m = len(construction.signed)
    signs = all_signs(m)
    S = signs.shape[0]
    if S * FIRST_PIECES * 4 > MAX_PIECE_EVALUATIONS:
        raise MechanismError(f"`mechanism`: {m} two-solution steps give {S} assemblies, more than the circuits' work "
                             f"bound certifies ({MAX_PIECE_EVALUATIONS:,} piece certificates)", "mechanism")
    tol = DEAD_POINT_RTOL * (hi - lo)
    if periodic:  # start the circle off the round angles, where symmetric designs put their dead points
        lo, hi = lo + OFFSET * (hi - lo) / FIRST_PIECES, hi + OFFSET * (hi - lo) / FIRST_PIECES
    edges = np.linspace(lo, hi, FIRST_PIECES + 1)
    edges[1:-1] += OFFSET * (hi - lo) / FIRST_PIECES * (not periodic)
    todo_a, todo_b = edges[:-1], edges[1:]
    final: list[tuple[float, float, np.ndarray, np.ndarray]] = []  # (a, b, label (S,), step (S,))
    evaluated = 0
    while todo_a.size:
        evaluated += todo_a.size * S
        if evaluated > MAX_PIECE_EVALUATIONS:
            raise _OverBound(f"`mechanism`: its circuits could not be certified within the work bound of "
                             f"{MAX_PIECE_EVALUATIONS:,} piece certificates over its {S} assemblies (a step flat over a "
                             "stretch of the input, or many dyads in series)")
        label, step = _classify_in_blocks(construction, todo_a, todo_b, signs, centred)
        undecided = (label == UNDECIDED).any(axis=0)
        small = (todo_b - todo_a) <= tol
        for p in np.flatnonzero(~undecided | small):
            final.append((float(todo_a[p]), float(todo_b[p]), label[:, p], step[:, p]))
        split = undecided & ~small
        a, b = todo_a[split], todo_b[split]
        mid = a + SPLIT * (b - a)
        todo_a, todo_b = np.concatenate([a, mid]), np.concatenate([mid, b])
    final.sort(key=lambda f: f[0])
    _check_guards(construction, final, signs, tol)
    roots, root_of = _roots(construction, final, signs, tol)
    arcs = _arcs(final, signs, roots, root_of, lo, hi, periodic)
    arcs, count = _connect(arcs, roots, construction)
    return Circuits(index, lo, hi, periodic, tuple(roots), tuple(arcs), count, evaluated)


INSIDE, OUTSIDE, ROOT_UP, ROOT_DOWN, UNDECIDED = 0, 1, 2, 3, 4

#: Halvings of a piece where a PRP dyad's two slots are not yet certified apart in angle.
GUARD_DEPTH = 24


def _check_guards(construction: Construction, final, signs: np.ndarray, tol: float) -> None:
    """Every PRP dyad whose slots turn against each other (`Construction.guarded`) certified off
    parallel wherever an assembly may exist (every piece not certified outside, halved where
    needed); a MechanismError naming the dyad where its link would run off to infinity."""
    guarded = construction.guarded
    if not guarded:
        return
    todo = [(a, b, np.flatnonzero(label != OUTSIDE)) for a, b, label, _ in final]
    todo = [(a, b, rows) for a, b, rows in todo if rows.size]
    for _ in range(GUARD_DEPTH):
        if not todo:
            return
        a = np.array([t[0] for t in todo])
        b = np.array([t[1] for t in todo])
        pts, deltas = construction.evaluate([Box.variable(a[None], b[None])], [signs[:, i:i + 1] for i in range(signs.shape[1])],
                                            BOXES)
        guards = construction.guards(pts, BOXES)
        nxt = []
        for p, (x, y, rows) in enumerate(todo):
            out = np.zeros(rows.size, bool)
            for d in deltas:
                out |= np.broadcast_to(d.hi, (signs.shape[0], a.size))[rows, p] < 0
            near = np.zeros(rows.size, bool)
            for g in guards:
                near |= np.broadcast_to(g.contains_zero(), (signs.shape[0], a.size))[rows, p]
            rows = rows[near & ~out]
            if rows.size == 0:
                continue
            if y - x <= tol:
                k = next(i for i, g in enumerate(guards)
                         if np.broadcast_to(g.contains_zero(), (signs.shape[0], a.size))[rows, p].any())
                s = guarded[k]
                raise MechanismError(f"`mechanism`: link {s.links[0]!r} slides along {s.links[1]!r} and joint {s.joint!r} in "
                                     f"a slot that can turn parallel to that track (near input {0.5 * (x + y):.6g}), where "
                                     "the link would run off to infinity: limit the input (`joint_limits`) to keep the "
                                     "slots apart", "mechanism")
            mid = x + SPLIT * (y - x)
            nxt += [(x, mid, rows), (mid, y, rows)]
        todo = nxt
    if todo:
        s = guarded[0]
        raise MechanismError(f"`mechanism`: the slots of the dyad of link {s.links[0]!r} and joint {s.joint!r} could not be "
                             "certified apart in angle within the circuits' work bound", "mechanism")


def _classify_in_blocks(construction: Construction, a: np.ndarray, b: np.ndarray, signs: np.ndarray,
                        centred: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """`_classify` over blocks of pieces and sign vectors small enough that every interval array of
    the evaluation holds at most `BLOCK_ELEMENTS` numbers (the memory an evaluation takes is about
    the linkage's points times that)."""
    S, P = signs.shape[0], a.size
    rows = max(1, BLOCK_ELEMENTS // (8 * P))
    pieces = max(1, BLOCK_ELEMENTS // (8 * min(rows, S)))
    label = np.empty((S, P), dtype=int)
    step = np.empty((S, P), dtype=int)
    for r0 in range(0, S, rows):
        for p0 in range(0, P, pieces):
            lab, stp = _classify(construction, a[p0:p0 + pieces], b[p0:p0 + pieces], signs[r0:r0 + rows], centred)
            label[r0:r0 + rows, p0:p0 + pieces], step[r0:r0 + rows, p0:p0 + pieces] = lab, stp
    return label, step


def _classify(construction: Construction, a: np.ndarray, b: np.ndarray, signs: np.ndarray,
              centred: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Per sign vector and piece `(S, P)`: INSIDE, OUTSIDE, ROOT_UP / ROOT_DOWN (one simple root of
    step `step`, the discriminant rising / falling through it) or UNDECIDED; `centred`: the pieces'
    enclosures centred step by step (`Construction.boxes`)."""
    S, P = signs.shape[0], a.size
    mid = 0.5 * (a + b)
    # one evaluation: the pieces, then their ends and middles as points
    boxes = construction.boxes(np.concatenate([a, a, b, mid]), np.concatenate([b, a, b, mid]), signs, centred)
    if not boxes:
        return np.zeros((S, P), dtype=int), np.full((S, P), -1)
    full = (S, 4 * P)
    blo = np.stack([np.broadcast_to(d.lo, full) for d in boxes])
    bhi = np.stack([np.broadcast_to(d.hi, full) for d in boxes])
    plo, phi = blo[..., P:], bhi[..., P:]
    dlo = np.stack([np.broadcast_to(d.dlo, full)[:, :P] for d in boxes])
    dhi = np.stack([np.broadcast_to(d.dhi, full)[:, :P] for d in boxes])
    # the natural enclosure, intersected with the mean-value form f(mid) + f'([a, b]) ([a, b] - mid)
    mlo, mhi = mul_bounds(dlo, dhi, a - mid, b - mid)
    lo = np.maximum(blo[..., :P], np.nextafter(plo[..., 2 * P:] + mlo, -np.inf))
    hi = np.minimum(bhi[..., :P], np.nextafter(phi[..., 2 * P:] + mhi, np.inf))
    monotone = (dlo > 0) | (dhi < 0)
    at_a = plo[..., :P], phi[..., :P]
    at_b = plo[..., P:2 * P], phi[..., P:2 * P]
    outside = (hi < 0).any(axis=0)
    positive = lo > 0
    inside = positive.all(axis=0)
    zero = ~positive
    one = zero.sum(axis=0) == 1
    k = np.argmax(zero, axis=0)

    def take(arr: np.ndarray) -> np.ndarray:
        return np.take_along_axis(arr, k[None], axis=0)[0]

    mono = take(monotone)
    a_neg, a_pos = take(at_a[1]) < 0, take(at_a[0]) > 0
    b_neg, b_pos = take(at_b[1]) < 0, take(at_b[0]) > 0
    up = one & mono & a_neg & b_pos
    down = one & mono & a_pos & b_neg
    label = np.full((S, P), UNDECIDED)
    label[up] = ROOT_UP
    label[down] = ROOT_DOWN
    label[one & mono & a_pos & b_pos] = INSIDE  # monotone and positive at both ends: positive throughout
    label[one & mono & a_neg & b_neg] = OUTSIDE
    label[inside] = INSIDE
    label[outside] = OUTSIDE
    step = np.where((label == ROOT_UP) | (label == ROOT_DOWN), k, -1)
    return label, step


def _roots(construction: Construction, final, signs: np.ndarray, tol: float) -> tuple[list[Root], dict]:
    """The certified roots (dead points, each enclosed to `tol` and certified again) and the change
    points, and for each `(piece index, sign vector index)` with one the index of its root."""
    keys: dict[tuple, int] = {}
    pending: list[tuple[int, int, tuple, float, float, int]] = []  # (step, sign row, pattern, a, b, direction)
    root_of: dict[tuple[int, int], int] = {}
    changes: list[Root] = []
    for p, (a, b, label, step) in enumerate(final):
        for s in range(signs.shape[0]):
            if label[s] in (ROOT_UP, ROOT_DOWN):
                k = int(step[s])
                pattern = tuple(int(signs[s, j]) for j in construction.ancestors[k])
                key = (k, pattern, a)
                if key not in keys:
                    keys[key] = len(pending)
                    pending.append((k, s, pattern, a, b, 1 if label[s] == ROOT_UP else -1))
                root_of[(p, s)] = keys[key]
    refined = _enclose(construction, pending, signs, tol)
    roots = [Root("dead", k, pattern, lo, hi, value) for (k, _, pattern, *_), (lo, hi, value) in zip(pending, refined)]
    # change points: undecided pieces at the resolution, one per run of such pieces
    for p, (a, b, label, step) in enumerate(final):
        rows = np.flatnonzero(label == UNDECIDED)
        if rows.size == 0:
            continue
        if changes and changes[-1].hi >= a - CHANGE_GAP * tol:  # one change point: its undecided pieces and those between
            index = len(roots) + len(changes) - 1
            old = changes[-1]
            changes[-1] = Root("change", old.step, (), old.lo, b, 0.5 * (old.lo + b), old.steps)
        else:
            flat = _flat_steps(construction, a, b, signs[rows])
            changes.append(Root("change", flat[0] if flat else -1, (), a, b, 0.5 * (a + b), tuple(flat)))
            index = len(roots) + len(changes) - 1
        for row in rows.tolist():
            root_of[(p, row)] = index
    # every piece within a change point's span belongs to it (for every sign vector)
    for c, change in enumerate(changes):
        index = len(roots) + c
        for p, (a, b, label, step) in enumerate(final):
            if change.lo <= a and b <= change.hi:
                label[:] = UNDECIDED
                for row in range(signs.shape[0]):
                    root_of[(p, row)] = index
    return roots + changes, root_of


def _flat_steps(construction: Construction, a: float, b: float, signs: np.ndarray) -> list[int]:
    boxes = construction.boxes(np.array([a]), np.array([b]), signs)
    return [k for k, d in enumerate(boxes) if bool(np.any(np.broadcast_to(d.contains_zero(), (signs.shape[0], 1))))]


def _enclose(construction: Construction, pending, signs: np.ndarray, tol: float) -> list[tuple[float, float, float]]:
    """Each pending root `(step, sign row, pattern, a, b, direction)` enclosed: located in floats
    (`_illinois`, to a few ulps), then `[r - tol / 2, r + tol / 2]` (within the certified piece,
    where the root is unique) certified by interval evaluations at both ends."""
    if not pending:
        return []
    k = np.array([p[0] for p in pending])
    rows = signs[[p[1] for p in pending]]
    a = np.array([p[3] for p in pending])
    b = np.array([p[4] for p in pending])
    direction = np.array([p[5] for p in pending], dtype=float)
    r = _illinois(construction, k, rows, a, b, direction)
    out: list[tuple[float, float, float] | None] = [None] * k.size
    for half in (0.4999 * tol, 0.125 * tol):
        todo = [i for i in range(k.size) if out[i] is None]
        if not todo:
            break
        left = np.maximum(a[todo], r[todo] - half)
        right = np.minimum(b[todo], r[todo] + half)
        ok = _certified_changes(construction, k[todo], rows[todo], left, right, direction[todo])
        for j, i in enumerate(todo):
            if ok[j]:
                out[i] = (float(left[j]), float(right[j]), float(r[i]))
    for i, got in enumerate(out):
        if got is None:
            raise ConstructionError(f"the dead point of step {int(k[i])} near input {r[i]:.17g} could not be enclosed "
                                    f"to {tol:.3g}")
    return out  # type: ignore[return-value]


def _illinois(construction: Construction, k: np.ndarray, rows: np.ndarray, a: np.ndarray, b: np.ndarray,
              direction: np.ndarray) -> np.ndarray:
    """Each discriminant's root in `[a, b]` (where it rises through 0 for `direction` +1), to a
    bracket of a few ulps: regula falsi with the Illinois rule, vectorised over the roots."""
    idx = np.arange(k.size)

    def f(u: np.ndarray) -> np.ndarray:
        _, D = construction.positions(u[:, None], rows)
        return D[idx, k] * direction

    lo, hi = a.copy(), b.copy()
    flo, fhi = f(lo), f(hi)
    side = np.zeros(k.size)
    for _ in range(100):
        width = hi - lo
        active = width > 8 * np.spacing(np.maximum(np.abs(lo), np.abs(hi)))
        if not active.any():
            break
        with np.errstate(invalid="ignore", divide="ignore"):
            mid = np.where(fhi != flo, hi - fhi * (hi - lo) / (fhi - flo), 0.5 * (lo + hi))
        mid = np.where((mid > lo) & (mid < hi), mid, 0.5 * (lo + hi))
        fm = f(mid)
        below = fm < 0
        # Illinois: halve the value kept at the end that stays twice in a row
        flo = np.where(active & below, fm, np.where(active & ~below & (side == -1), flo * 0.5, flo))
        fhi = np.where(active & ~below, fm, np.where(active & below & (side == 1), fhi * 0.5, fhi))
        lo = np.where(active & below, mid, lo)
        hi = np.where(active & ~below, mid, hi)
        side = np.where(active, np.where(below, 1, -1), side)
    return 0.5 * (lo + hi)


def _certified_changes(construction: Construction, k: np.ndarray, rows: np.ndarray, left: np.ndarray, right: np.ndarray,
                       direction: np.ndarray) -> np.ndarray:
    """Whether each discriminant `k[i]` (signs `rows[i]`) is certified below 0 at `left[i]` and above
    at `right[i]` (for `direction` +1; reversed for -1), one interval evaluation for all."""
    n = k.size
    points = np.concatenate([left, right])
    boxes = construction.boxes(points, points, rows)
    i = np.arange(n)
    L = np.stack([np.broadcast_to(d.lo, (n, 2 * n)) for d in boxes])[k, i]  # (n, 2n): each root's own step and signs
    H = np.stack([np.broadcast_to(d.hi, (n, 2 * n)) for d in boxes])[k, i]
    at_left = np.maximum(L[i, i] * direction, H[i, i] * direction)
    at_right = np.minimum(L[i, n + i] * direction, H[i, n + i] * direction)
    return (at_left < 0) & (at_right > 0)


def _arcs(final, signs: np.ndarray, roots: list[Root], root_of: dict, lo: float, hi: float, periodic: bool) -> list[Arc]:
    """The maximal runs of inside pieces of each sign vector, with their ends."""
    arcs: list[Arc] = []
    for s in range(signs.shape[0]):
        key = tuple(int(v) for v in signs[s])
        runs: list[list] = []  # [start End, start value, end End, end value]
        current: list | None = None
        after: list | None = None  # the change point just passed: where a run that follows starts
        for p, (a, b, label, _) in enumerate(final):
            lab = label[s]
            if lab == INSIDE:
                if current is None:
                    current = after if after is not None else [End("limit", a), a]
                after = None
                continue
            if lab == ROOT_DOWN:  # feasible on the left
                r = roots[root_of[(p, s)]]
                if current is None:
                    current = after if after is not None else [End("limit", a), a] if p == 0 else None
                if current is not None:
                    runs.append([*current, End("dead", r.value, root_of[(p, s)]), r.value])
                current = after = None
                continue
            if current is not None:
                end = End("change", a, root_of[(p, s)]) if lab == UNDECIDED else End("limit", a)
                runs.append([*current, end, a])
                current = None
            after = None
            if lab == ROOT_UP:
                idx = root_of[(p, s)]
                current = [End("dead", roots[idx].value, idx), roots[idx].value]
            elif lab == UNDECIDED:
                after = [End("change", b, root_of[(p, s)]), b]
        if current is not None:
            runs.append([*current, End("limit", hi), hi])
        if periodic and len(runs) >= 1 and runs[0][0].kind == "limit" and runs[-1][2].kind == "limit" \
                and runs[0][1] == lo and runs[-1][3] == hi:
            if len(runs) == 1:
                arcs.append(Arc(len(arcs), key, lo, hi, None, -1))
                continue
            first, last = runs.pop(0), runs.pop()
            runs.append([last[0], last[1], first[2], first[3] + (hi - lo)])
        for start, u0, end, u1 in runs:
            arcs.append(Arc(len(arcs), key, u0, u1, (start, end), -1))
    return arcs


def _connect(arcs: list[Arc], roots: list[Root], construction: Construction) -> tuple[list[Arc], int]:
    """Union the arcs that meet at a dead point (signs differing in the flat step only) or at a
    change point (signs differing in the steps flat there); number the circuits, the drawn one first."""
    parent = list(range(len(arcs)))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    at: dict[int, list[Arc]] = {}
    for arc in arcs:
        for end in arc.ends or ():
            if end.root >= 0:
                at.setdefault(end.root, []).append(arc)
    for index, meeting in at.items():
        root = roots[index]
        flat = {root.step} if root.kind == "dead" else set(root.steps)
        for x in meeting:
            for y in meeting:
                if x.id < y.id and all(sx == sy for j, (sx, sy) in enumerate(zip(x.signs, y.signs)) if j not in flat):
                    parent[find(x.id)] = find(y.id)
    drawn = tuple(int(s) for s in construction.drawn_signs)
    order: dict[int, int] = {}
    first = [a for a in arcs if a.signs == drawn]
    for arc in first + arcs:
        order.setdefault(find(arc.id), len(order))
    out = [Arc(a.id, a.signs, a.lo, a.hi, a.ends, order[find(a.id)]) for a in arcs]
    return out, len(order)
