"""The certified clearance of a linkage's motion among obstacles (api.md "Linkages", obstacles.md
section 2 for the single loop's): not only at the samples but between them.

Shapes: a binary link is the segment between its two fixed joints; a plate is the convex hull of
its fixed joints (an obstacle inside it touches it); a link's distance to an obstacle is the
least over its edges, and a moving link is clear when that is at least the margin (`clearance +
link_width` of the `Obstacles`; more than 0 with no margin: touching is a contact, as for single
loops, `planner.obstacles.is_clear`). The ground does not move and is not checked.

Between samples: over the stretch of the inputs from one sample to the next (a straight leg, or a
spline's step padded by its bow, `max |u''| h^2 / 8`), the constructions evaluated on interval
enclosures (`Construction.evaluate` on `Box`es, each step centred) enclose every joint's position;
every point of a link, a fixed combination of its joints, then moves at most `D`, the largest
distance from a joint's place at a sample to its enclosure's corners, so the link's clearance
over the step is at least its clearance at that sample less `D`. On a straight leg the
enclosures' derivatives also bound every point's speed, so its path over the step is at most `l`
long and at every moment it is within `l / 2` of where it is at one end or the other: the
clearance is at least the mean of the two ends' less `l / 2` (whichever bound is larger holds). A step whose bound falls short
although its samples are clear is halved at its middle input (an exact sample), down to
`MAX_HALVINGS` times; one still uncertain then is a contact, named by the inputs' values, the
link and the obstacle.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner.obstacles import CollisionError, Obstacles
from planner.obstacles.clearance import is_clear
from planner.obstacles.model import _all_distances

from .construct import BOXES, Construction, half_width
from .interval import Box

__all__ = ["LinkageClearance", "check_linkage_clearance", "link_clearances"]

#: Halvings of a step before an uncertain step counts as a contact (as for single loops).
MAX_HALVINGS = 6


@dataclass(frozen=True)
class LinkageClearance:
    """A path's certified clearance: the least distance less the margin `min` (a lower bound
    between samples, exact at one), at the step starting at `sample`, of `link` to `obstacle`."""

    min: float
    sample: int
    link: str
    obstacle: str


def _shapes(construction: Construction) -> list[tuple[int, list[tuple[int, int]], list[int]]]:
    """Per moving link: its index, its edges as joint index pairs (a plate's hull, in order), and
    for a plate the hull's joints (for containment), else []."""
    L = construction.linkage
    out: list[tuple[int, list[tuple[int, int]], list[int]]] = []
    for b, lk in enumerate(L.links):
        fixed = [L.index(j) for j in L.fixed(lk)]
        if all(L.joints[k].ground for k in fixed):
            continue
        if len(fixed) == 2:
            out.append((b, [(fixed[0], fixed[1])], []))
            continue
        pts = np.array([L.joints[k].at for k in fixed])
        hull = _hull_order(pts)
        ring = [fixed[i] for i in hull]
        out.append((b, list(zip(ring, ring[1:] + ring[:1], strict=True)), ring if len(ring) >= 3 else []))
    return out


def _hull_order(pts: np.ndarray) -> list[int]:
    """The indices of the convex hull of `pts (n, 2)`, counter-clockwise (monotone chain)."""
    order = sorted(range(len(pts)), key=lambda i: (pts[i, 0], pts[i, 1]))

    def turn(o: int, a: int, b: int) -> float:
        return float((pts[a, 0] - pts[o, 0]) * (pts[b, 1] - pts[o, 1]) - (pts[a, 1] - pts[o, 1]) * (pts[b, 0] - pts[o, 0]))

    lower: list[int] = []
    for i in order:
        while len(lower) >= 2 and turn(lower[-2], lower[-1], i) <= 0:
            lower.pop()
        lower.append(i)
    upper: list[int] = []
    for i in reversed(order):
        while len(upper) >= 2 and turn(upper[-2], upper[-1], i) <= 0:
            upper.pop()
        upper.append(i)
    return lower[:-1] + upper[:-1]


def link_clearances(construction: Construction, X: np.ndarray, obstacles: Obstacles) -> tuple[np.ndarray, np.ndarray]:
    """Each moving link's distance to its nearest obstacle `(K, B)` (inf for the ground's links;
    0 where they meet) and that obstacle's index `(K, B)`, at points `X` `(K, P, 2)`."""
    K = X.shape[0]
    B = len(construction.linkage.links)
    dist = np.full((K, B), np.inf)
    which = np.zeros((K, B), dtype=int)
    if not len(obstacles):
        return dist, which
    packed = obstacles.packed
    anchors = np.array(packed.anchors)
    for b, edges, ring in _shapes(construction):
        best = np.full((len(obstacles), K), np.inf)
        for p, q in edges:
            a, d = X[:, p], X[:, q] - X[:, p]
            inv = 1.0 / np.maximum((d * d).sum(axis=1), 1e-300)
            np.minimum(best, _all_distances(a[:, 0], a[:, 1], d[:, 0], d[:, 1], inv, packed), out=best)
        if ring:  # an obstacle inside the plate touches it
            inside = np.ones((len(obstacles), K), dtype=bool)
            for p, q in zip(ring, ring[1:] + ring[:1], strict=True):
                e = X[:, q] - X[:, p]
                r = anchors[:, None, :] - X[None, :, p]
                inside &= (e[None, :, 0] * r[..., 1] - e[None, :, 1] * r[..., 0]) >= 0
            best[inside] = 0.0
        which[:, b] = np.argmin(best, axis=0)
        dist[:, b] = best.min(axis=0)
    return dist, which


def _enclosures(construction: Construction, U0: np.ndarray, U1: np.ndarray, signs: np.ndarray,
                pad: np.ndarray) -> list[tuple[np.ndarray, ...]]:
    """Every point's enclosure `(xlo, xhi, ylo, yhi)` each `(S,)` over the straight stretches of
    the inputs from `U0` to `U1` `(S, a)` (each input widened by `pad` `(S, a)`), with signs `(S, m)`,
    and a bound on its speed along the stretch (per unit of it; meaningless where widened)."""
    S, a = U0.shape
    t0, t1 = np.zeros((1, S)), np.ones((1, S))
    t = Box.variable(t0, t1)
    mid = np.full((1, S), 0.5)
    tm = Box.of(mid, mid, 1.0, 1.0)
    widen = [Box.of(-pad[:, i][None], pad[:, i][None], 0.0, 0.0) for i in range(a)]
    inputs = [t * (U1[:, i] - U0[:, i])[None] + U0[:, i][None] + widen[i] for i in range(a)]
    centre = [tm * (U1[:, i] - U0[:, i])[None] + U0[:, i][None] + widen[i] for i in range(a)]
    cols = [signs[:, k][None] for k in range(signs.shape[1])]
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        pts, _ = construction.evaluate(inputs, cols, BOXES, centre=(centre, half_width(t0, t1, mid)))
    out = []
    for x, y in pts:
        xb = x if isinstance(x, Box) else Box.of(np.full((1, S), x), np.full((1, S), x))
        yb = y if isinstance(y, Box) else Box.of(np.full((1, S), y), np.full((1, S), y))
        speed = np.hypot(np.maximum(np.abs(xb.d[0]), np.abs(xb.d[1])), np.maximum(np.abs(yb.d[0]), np.abs(yb.d[1])))
        out.append(tuple(np.broadcast_to(v, (1, S))[0] for v in (xb.v[0], xb.v[1], yb.v[0], yb.v[1], speed)))
    return out


def _travel(X: np.ndarray, boxes, joints: list[int]) -> np.ndarray:
    """`(S,)`: the largest distance from any of `joints`' places `X` `(S, P, 2)` to the corners of
    its enclosure over the step."""
    out = np.zeros(X.shape[0])
    for k in joints:
        xlo, xhi, ylo, yhi, _ = boxes[k]
        dx = np.maximum(np.abs(xlo - X[:, k, 0]), np.abs(xhi - X[:, k, 0]))
        dy = np.maximum(np.abs(ylo - X[:, k, 1]), np.abs(yhi - X[:, k, 1]))
        out = np.maximum(out, np.nextafter(np.hypot(dx, dy), np.inf))
    return out


def check_linkage_clearance(construction: Construction, U: np.ndarray, signs: np.ndarray, X: np.ndarray,
                            obstacles: Obstacles, words: Callable[[np.ndarray], str],
                            bow: np.ndarray | None = None) -> LinkageClearance:
    """Certify that the motion with inputs `U` `(K, a)`, signs `(K, m)` and points `X` `(K, P, 2)`
    keeps every moving link clear of every obstacle, between samples too (straight steps of the
    inputs, each widened by `bow` `(K - 1, a)` when given: a spline's bow). `words(u)` names inputs
    `(a,)` in the request's units. Raises CollisionError naming the first contact found."""
    L = construction.linkage
    if not len(obstacles):
        return LinkageClearance(float("inf"), 0, "", "")
    margin = obstacles.margin
    shapes = _shapes(construction)
    dist, which = link_clearances(construction, X, obstacles)
    bad = ~is_clear(dist - margin, margin)
    if bad.any():
        k, b = np.argwhere(bad)[0]
        raise _contact(L, obstacles, words(U[k]), int(k), int(b), int(which[k, b]), float(dist[k, b] - margin), True)
    joints_of = {b: sorted({p for e in edges for p in e}) for b, edges, _ in shapes}
    least = (float("inf"), 0, "", "")
    # the steps to certify: (first sample, inputs at both ends, points at both ends, clearances, depth)
    idx = np.arange(U.shape[0] - 1)
    U0, U1 = U[:-1], U[1:]
    X0, X1 = X[:-1], X[1:]
    D0, D1 = dist[:-1], dist[1:]
    pad = np.zeros_like(U0) if bow is None else np.asarray(bow, dtype=float)
    sg = signs[1:]  # the step's signs (`sampling.join`: a junction has the leg before's)
    for depth in range(MAX_HALVINGS + 1):
        if idx.size == 0:
            break
        boxes = _enclosures(construction, U0, U1, sg, pad)
        straight = ~(pad > 0).any(axis=1)
        lower = np.full((idx.size, len(L.links)), np.inf)
        for b, edges, _ in shapes:
            j = joints_of[b]
            lower[:, b] = np.maximum(D0[:, b] - _travel(X0, boxes, j), D1[:, b] - _travel(X1, boxes, j))
            # on a straight stretch a point's path is at most its speed bound long, so at every moment
            # it is within half of that of where it is at one end or the other
            length = np.nextafter(np.max([boxes[k][4] for k in j], axis=0), np.inf)
            arc = np.nextafter(0.5 * (D0[:, b] + D1[:, b] - length), -np.inf)
            lower[:, b] = np.where(straight, np.maximum(lower[:, b], arc), lower[:, b])
        short = (~is_clear(lower - margin, margin)).any(axis=1)
        ok = ~short
        if ok.any():
            b = np.argmin(lower[ok].min(axis=0))
            s = int(np.argmin(lower[ok][:, b]))
            value = float(lower[ok][s, b] - margin)
            if value < least[0]:
                least = (value, int(idx[ok][s]), L.links[b].name, obstacles.names[int(which[min(int(idx[ok][s]), which.shape[0] - 1), b])])
        if not short.any():
            break
        if depth == MAX_HALVINGS:
            s = int(np.flatnonzero(short)[0])
            b = int(np.argmin(lower[s]))
            raise _contact(L, obstacles, words(0.5 * (U0[s] + U1[s])), int(idx[s]), b,
                           int(which[min(int(idx[s]), which.shape[0] - 1), b]), float(lower[s, b] - margin), False)
        # halve the uncertain steps at their middle inputs (exact samples with the step's signs)
        Um = 0.5 * (U0[short] + U1[short])
        Xm, _ = construction.positions(Um, sg[short])
        Dm, _ = link_clearances(construction, Xm, obstacles)
        if (~is_clear(Dm - margin, margin)).any():
            s, b = np.argwhere(~is_clear(Dm - margin, margin))[0]
            raise _contact(L, obstacles, words(Um[s]), int(idx[short][s]), int(b),
                           int(link_clearances(construction, Xm[s:s + 1], obstacles)[1][0, b]),
                           float(Dm[s, b] - margin), True)
        idx = np.concatenate([idx[short], idx[short]])
        U0, U1 = np.concatenate([U0[short], Um]), np.concatenate([Um, U1[short]])
        X0, X1 = np.concatenate([X0[short], Xm]), np.concatenate([Xm, X1[short]])
        D0, D1 = np.concatenate([D0[short], Dm]), np.concatenate([Dm, D1[short]])
        pad = np.concatenate([pad[short], pad[short]]) * 0.25  # a bow over half the step is a quarter
        sg = np.concatenate([sg[short], sg[short]])
    return LinkageClearance(*least)


def _contact(L, obstacles: Obstacles, where: str, sample: int, link: int, obstacle: int, distance: float,
             at_sample: bool) -> CollisionError:
    name = obstacles.names[obstacle]
    place = f"at sample {sample}" if at_sample else f"between samples {sample} and {sample + 1}"
    what = "meets" if at_sample else "cannot be certified clear of"
    return CollisionError(f"the motion {what} obstacle {name!r} {place}, at {where}: link {L.links[link].name!r} comes "
                          f"within the margin ({distance:.3g} past it)", "obstacles", sample, link, name, distance)
