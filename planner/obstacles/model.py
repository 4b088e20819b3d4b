"""Obstacles in the planner's frame (obstacles.md sections 1 and 3): points, discs and convex
polygons, validated once into an `Obstacles` value object with the `clearance` every moving link
keeps and the links' half-width `link_width`; the distance of every link to the nearest
obstacle along a path; and the winding number of the joint polygon about each obstacle, which
no collision-free motion can change.

Link `i` is the segment from joint `i` to joint `i + 1` (`Linkage.joint_positions`); link 0, the
base, never moves. Distances are closed form (segment to point, segment to convex polygon: 0
when they meet, by the separating axis test) and vectorised over samples, in row blocks.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from planner._blocks import for_blocks
from planner.core import kernels
from planner.errors import PlannerError
from planner.loop.linkage import Linkage

__all__ = ["Obstacle", "ObstacleError", "Obstacles", "closest_points", "link_clearance", "link_clearance_reference",
           "winding_numbers"]

#: A polygon whose hull's area is at most this fraction of its bounding box's squared size is
#: degenerate (collinear or repeated vertices).
DEGENERATE_AREA_RTOL = 1e-12
#: The kinds an obstacle may be, as a request gives them.
KINDS = ("point", "disc", "polygon")
#: Consecutive links bounded by one box when capped distances are bounded (`link_clearance`):
#: 16, 32, 64 and 128 certified bench.obstacles' 10,000-link paths within 8 % of each other.
CHUNK = 32


class ObstacleError(PlannerError):
    """An obstacle, the clearance or the link width is malformed, or the base link, the start
    or the goal lies within the clearance of an obstacle."""

    default_field = "obstacles"


@dataclass(frozen=True)
class Obstacle:
    """One obstacle: `kind` ("point", "disc" or "polygon"), `name`, `vertices (m, 2)` (a point's
    or a disc's centre, m = 1; a polygon's convex hull counter-clockwise, m >= 3) and `radius`
    (a disc's; 0 otherwise)."""

    kind: str
    name: str
    vertices: np.ndarray
    radius: float = 0.0

    @cached_property
    def anchor(self) -> np.ndarray:
        """A point of the obstacle `(2,)` (the centre, or the hull's vertex mean), about which a
        winding number is taken."""
        mean = self.vertices.sum(axis=0) / self.vertices.shape[0]  # numpy's mean, without its wrapper
        mean.setflags(write=False)
        return mean

    @cached_property
    def reach(self) -> float:
        """The radius of a circle about `anchor` that holds the obstacle."""
        return self.radius + float(np.sqrt(((self.vertices - self.anchor) ** 2).sum(axis=1)).max())


def _point(value: object, name: str) -> np.ndarray:
    try:
        p = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ObstacleError(f"`{name}` must be a point [x, y], got {value!r}", name) from None
    if p.shape != (2,) or not np.isfinite(p).all():
        raise ObstacleError(f"`{name}` must be a finite point [x, y], got {value!r}", name)
    return p


def _hull(points: np.ndarray) -> np.ndarray:
    """The convex hull `(h, 2)` of `points (m, 2)`, counter-clockwise, without collinear
    vertices (Andrew's monotone chain)."""
    pts = sorted(set(map(tuple, points.tolist())))

    def half(seq: list) -> list:
        out: list = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1], dtype=float).reshape(-1, 2)


def _area(vertices: list) -> float:
    """The signed area of the polygon of `vertices` `[[x, y], ...]` in order (the shoelace sum;
    a few vertices, so plain floats)."""
    return 0.5 * math.fsum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(vertices, vertices[1:] + vertices[:1]))


def _obstacle(spec: object, k: int) -> Obstacle:
    """One obstacle of a request's list: `{"point": [x, y]}`, `{"disc": {"center", "radius"}}`
    or `{"polygon": [[x, y], ...]}`, each with an optional `"name"`."""
    where = f"obstacles[{k}]"
    if isinstance(spec, Obstacle):
        return spec
    kinds = [key for key in KINDS if isinstance(spec, Mapping) and key in spec]
    extra = sorted(set(spec) - {*KINDS, "name"}) if isinstance(spec, Mapping) else []
    if not isinstance(spec, Mapping) or len(kinds) != 1 or extra:
        got = f"keys {sorted(spec)}" if isinstance(spec, Mapping) else repr(spec)
        raise ObstacleError(f"`{where}` must be one of {{\"point\"}}, {{\"disc\"}} or {{\"polygon\"}} (with an optional "
                            f"\"name\"), got {got}", where)
    kind = kinds[0]
    name = str(spec.get("name", f"#{k}"))
    if kind == "point":
        return Obstacle("point", name, _point(spec["point"], f"{where}.point")[None])
    if kind == "disc":
        disc = spec["disc"]
        if not isinstance(disc, Mapping) or set(disc) != {"center", "radius"}:
            raise ObstacleError(f"`{where}.disc` must be {{\"center\": [x, y], \"radius\": r}}", f"{where}.disc")
        centre = _point(disc["center"], f"{where}.disc.center")
        try:
            radius = float(disc["radius"])
        except (TypeError, ValueError):
            raise ObstacleError(f"`{where}.disc.radius` must be a number, got {disc['radius']!r}", f"{where}.disc.radius") from None
        if not (math.isfinite(radius) and radius >= 0):
            raise ObstacleError(f"`{where}.disc.radius` is {radius:g}: a radius must be finite and >= 0",
                                f"{where}.disc.radius")
        return Obstacle("disc", name, centre[None], radius)
    try:
        pts = np.asarray(spec["polygon"], dtype=float)
    except (TypeError, ValueError):
        raise ObstacleError(f"`{where}.polygon` must be a list of points [x, y]", f"{where}.polygon") from None
    if pts.ndim != 2 or pts.shape[1] != 2 or not np.isfinite(pts).all():
        raise ObstacleError(f"`{where}.polygon` must be a list of finite points [x, y], got shape {pts.shape}",
                            f"{where}.polygon")
    hull = _hull(pts) if pts.shape[0] >= 3 else pts
    size = float(np.ptp(pts, axis=0).max()) if pts.size else 0.0
    area = _area(hull.tolist()) if hull.shape[0] >= 3 else 0.0
    if hull.shape[0] < 3 or area <= DEGENERATE_AREA_RTOL * size * size:
        raise ObstacleError(f"`{where}.polygon` is degenerate: its {pts.shape[0]} vertices span no area (fewer than three, "
                            "collinear or repeated); give a point, a disc, or three or more vertices that span an area",
                            f"{where}.polygon")
    return Obstacle("polygon", name, hull)


def _non_negative(value: object, name: str) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ObstacleError(f"`{name}` must be a number, got {value!r}", name) from None
    if not (math.isfinite(x) and x >= 0):
        raise ObstacleError(f"`{name}` is {x:g}: it must be finite and >= 0", name)
    return x


@dataclass(frozen=True)
class Obstacles:
    """Validated obstacles: `items`, the `clearance` every moving link keeps from each and the
    links' half-width `link_width` (capsules); a link is clear when its distance to every
    obstacle is at least `margin = clearance + link_width`. Build with `Obstacles.of`."""

    items: tuple[Obstacle, ...]
    clearance: float = 0.0
    link_width: float = 0.0

    @classmethod
    def of(cls, obstacles: Iterable[object] | Obstacles, clearance: object = 0.0, link_width: object = 0.0) -> Obstacles:
        """Obstacles from a request's list (see `_obstacle`) or `Obstacle`s; an `ObstacleError`
        naming the field for anything malformed, and for repeated names."""
        if isinstance(obstacles, Obstacles):
            return obstacles
        if isinstance(obstacles, (str, bytes, Mapping)) or not isinstance(obstacles, Iterable):
            raise ObstacleError(f"`obstacles` must be a list of obstacles, got {type(obstacles).__name__}")
        items = tuple(_obstacle(spec, k) for k, spec in enumerate(obstacles))
        names = [o.name for o in items]
        if len(set(names)) != len(names):
            dup = next(x for x in names if names.count(x) > 1)
            raise ObstacleError(f"`obstacles` repeat the name {dup!r}: names must be distinct")
        return cls(items, _non_negative(clearance, "clearance"), _non_negative(link_width, "link_width"))

    def scaled(self, factor: float) -> Obstacles:
        """These obstacles, the clearance and the link width in units `factor` times smaller
        (the refiner works on lengths normalised by their sum)."""
        items = tuple(Obstacle(o.kind, o.name, o.vertices / factor, o.radius / factor) for o in self.items)
        return Obstacles(items, self.clearance / factor, self.link_width / factor)

    def moved(self, offset: object) -> Obstacles:
        """These obstacles translated by `offset (2,)` (from the pivots' frame to the planner's,
        `-Mechanism.origin`)."""
        shift = np.asarray(offset, dtype=float).reshape(2)
        if not shift.any():
            return self
        items = tuple(Obstacle(o.kind, o.name, o.vertices + shift, o.radius) for o in self.items)
        return Obstacles(items, self.clearance, self.link_width)

    @property
    def margin(self) -> float:
        """The distance each moving link keeps from every obstacle: clearance + link width."""
        return self.clearance + self.link_width

    @property
    def names(self) -> list[str]:
        return [o.name for o in self.items]

    def __len__(self) -> int:
        return len(self.items)

    @cached_property
    def packed(self) -> _Packed:
        """The obstacles' geometry in flat arrays (`link_clearance` measures all at once)."""
        return _Packed.of(self)


def _point_distance(ax: np.ndarray, ay: np.ndarray, dx: np.ndarray, dy: np.ndarray, inv: np.ndarray,
                    px: object, py: object) -> np.ndarray:
    """Distances from points `(px, py)` to the segments from `(ax, ay)` along `(dx, dy)`, whose
    squared lengths are `1 / inv` (all broadcast together, coordinates as separate arrays)."""
    rx, ry = px - ax, py - ay
    t = rx * dx
    t += ry * dy
    t *= inv
    np.clip(t, 0.0, 1.0, out=t)
    return np.hypot(rx - t * dx, ry - t * dy)


def _polygon_distance(ax: np.ndarray, ay: np.ndarray, dx: np.ndarray, dy: np.ndarray, inv: np.ndarray,
                      hull: np.ndarray) -> np.ndarray:
    """Distances of the segments from `(ax, ay)` along `(dx, dy)` (`1 / inv` their squared
    lengths) to the convex polygon `hull (h, 2)` (counter-clockwise): 0 where they meet (no
    separating axis among the hull's edge normals and the segment's own normal), else the least
    distance from a hull vertex to the segment or from a segment end to a hull edge."""
    bx, by = ax + dx, ay + dy
    apart = np.zeros(ax.shape, dtype=bool)  # separated by one of the hull's edges
    left = np.ones(ax.shape, dtype=bool)  # the hull wholly left of the segment's line
    right = np.ones(ax.shape, dtype=bool)
    best = np.full(ax.shape, np.inf)
    for (x0, y0), (x1, y1) in zip(hull.tolist(), np.roll(hull, -1, axis=0).tolist(), strict=True):
        ex, ey = x1 - x0, y1 - y0  # the edge; its outward normal is (ey, -ex)
        apart |= (((ax - x0) * ey - (ay - y0) * ex) > 0) & (((bx - x0) * ey - (by - y0) * ex) > 0)
        cross = dx * (y0 - ay) - dy * (x0 - ax)
        left &= cross > 0
        right &= cross < 0
        np.minimum(best, _point_distance(ax, ay, dx, dy, inv, x0, y0), out=best)
        edge_inv = 1.0 / (ex * ex + ey * ey)
        np.minimum(best, _point_distance(x0, y0, ex, ey, edge_inv, ax, ay), out=best)
        np.minimum(best, _point_distance(x0, y0, ex, ey, edge_inv, bx, by), out=best)
    best[~(apart | left | right)] = 0.0
    return best


def _distance(ax: np.ndarray, ay: np.ndarray, dx: np.ndarray, dy: np.ndarray, inv: np.ndarray, o: Obstacle) -> np.ndarray:
    """Distances of the segments from `(ax, ay)` along `(dx, dy)` to obstacle `o`."""
    if o.kind == "polygon":
        return _polygon_distance(ax, ay, dx, dy, inv, o.vertices)
    (px, py), = o.vertices.tolist()
    return np.maximum(_point_distance(ax, ay, dx, dy, inv, px, py) - o.radius, 0.0)


@dataclass(frozen=True)
class _Packed:
    """Every obstacle's geometry in flat arrays, so that one pass of array operations measures a
    block of links against all of them (`_all_distances`): each obstacle's `anchors` and
    `reaches` (as `Obstacle` gives them); the points' and discs' obstacle indices `circles (C,)`,
    centres `cx, cy (C,)` and radii `radius (C,)`; the polygons' obstacle indices `polygons
    (P,)`, their vertices one polygon after another `vx, vy (V,)`, each vertex's edge to the next
    `ex, ey (V,)` with `1 / |edge|^2` `einv (V,)`, and each polygon's vertices `spans` (`(lo, hi)`
    per polygon)."""

    count: int
    anchors: list[list[float]]
    reaches: list[float]
    circles: np.ndarray
    cx: np.ndarray
    cy: np.ndarray
    radius: np.ndarray
    polygons: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    ex: np.ndarray
    ey: np.ndarray
    einv: np.ndarray
    spans: list[tuple[int, int]]

    @classmethod
    def of(cls, obstacles: Obstacles) -> _Packed:
        items = obstacles.items
        circles = [j for j, o in enumerate(items) if o.kind != "polygon"]
        polygons = [j for j, o in enumerate(items) if o.kind == "polygon"]
        centres = np.array([items[j].vertices[0] for j in circles]).reshape(-1, 2)
        hulls = [items[j].vertices for j in polygons]
        v = np.concatenate(hulls) if hulls else np.zeros((0, 2))
        e = (np.concatenate([np.vstack((h[1:], h[:1])) for h in hulls]) if hulls else np.zeros((0, 2))) - v  # next vertex
        ends = np.cumsum([h.shape[0] for h in hulls]).tolist()
        spans = [(end - h.shape[0], end) for h, end in zip(hulls, ends, strict=True)]
        return cls(len(items), [o.anchor.tolist() for o in items], [o.reach for o in items],
                   np.array(circles, dtype=int), centres[:, 0].copy(), centres[:, 1].copy(),
                   np.array([items[j].radius for j in circles], dtype=float), np.array(polygons, dtype=int),
                   v[:, 0].copy(), v[:, 1].copy(), e[:, 0].copy(), e[:, 1].copy(),
                   1.0 / (e[:, 0] * e[:, 0] + e[:, 1] * e[:, 1]), spans)

    @property
    def width(self) -> int:
        """About the temporaries per link of `_all_distances` (sizes its row blocks)."""
        return max(8, 2 * (self.circles.size + self.vx.size))

    @cached_property
    def per_obstacle(self) -> tuple[np.ndarray, ...]:
        """The compiled core's arrays (`planner._core.link_clearance`), each `(M,)`: kind (0 a point
        or disc, 1 a polygon), centre `px, py` and `radius`, anchor `ox, oy`, `reach`, and each
        polygon's vertices `lo .. hi`; then the vertices' `vx, vy, ex, ey, einv` `(V,)`."""
        M = self.count
        kind, px, py, radius = np.zeros(M, dtype=np.int32), np.zeros(M), np.zeros(M), np.zeros(M)
        lo, hi = np.zeros(M, dtype=np.intp), np.zeros(M, dtype=np.intp)
        kind[self.polygons] = 1
        px[self.circles], py[self.circles], radius[self.circles] = self.cx, self.cy, self.radius
        for j, (a, b) in zip(self.polygons.tolist(), self.spans, strict=True):
            lo[j], hi[j] = a, b
        anchors = np.array(self.anchors, dtype=float).reshape(M, 2)
        return (kind, px, py, radius, np.ascontiguousarray(anchors[:, 0]), np.ascontiguousarray(anchors[:, 1]),
                np.array(self.reaches, dtype=float), lo, hi, self.vx, self.vy, self.ex, self.ey, self.einv)


def _all_distances(ax: np.ndarray, ay: np.ndarray, dx: np.ndarray, dy: np.ndarray, inv: np.ndarray,
                   packed: _Packed) -> np.ndarray:
    """Distances `(M, E)` of the segments from `(ax, ay)` along `(dx, dy)` (all `(E,)`, `1 / inv`
    their squared lengths) to each of the `M` obstacles: the same arithmetic as `_distance`, done
    for every obstacle at once (obstacles on the first axis, so that each polygon's reductions
    over its vertices are elementwise over whole rows, and the inner loops run along `E`)."""
    out = np.empty((packed.count, ax.size))
    if packed.circles.size:
        d = _point_distance(ax, ay, dx, dy, inv, packed.cx[:, None], packed.cy[:, None])
        d -= packed.radius[:, None]
        out[packed.circles] = np.maximum(d, 0.0)
    if packed.polygons.size:
        x0, y0, ex, ey, einv = (v[:, None] for v in (packed.vx, packed.vy, packed.ex, packed.ey, packed.einv))
        bx, by = ax + dx, ay + dy
        apart = (((ax - x0) * ey - (ay - y0) * ex) > 0) & (((bx - x0) * ey - (by - y0) * ex) > 0)
        cross = dx * (y0 - ay) - dy * (x0 - ax)
        left, right = cross > 0, cross < 0
        best = _point_distance(ax, ay, dx, dy, inv, x0, y0)
        np.minimum(best, _point_distance(x0, y0, ex, ey, einv, ax, ay), out=best)
        np.minimum(best, _point_distance(x0, y0, ex, ey, einv, bx, by), out=best)
        for j, (lo, hi) in zip(packed.polygons.tolist(), packed.spans, strict=True):  # (ufunc.reduceat is slower)
            least = best[lo:hi].min(axis=0)
            least[~(apart[lo:hi].any(axis=0) | left[lo:hi].all(axis=0) | right[lo:hi].all(axis=0))] = 0.0
            out[j] = least
    return out


def _outputs(path: object, obstacles: Obstacles, cap: object
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
    """`link_clearance`'s inputs and outputs: the angles `(K, n)`, the distances (inf) and nearest
    obstacles (0) to fill `(K, n)`, the caps broadcast to `(K, n)`, and whether every one is inf."""
    th = np.atleast_2d(np.asarray(path, dtype=float))
    dist = np.full(th.shape, np.inf)
    which = np.zeros(th.shape, dtype=np.int64)
    caps = np.broadcast_to(np.asarray(cap, dtype=float), th.shape)
    return th, dist, which, caps, not np.isfinite(caps).any()


def link_clearance(linkage: Linkage, path: object, obstacles: Obstacles,
                   cap: object = np.inf) -> tuple[np.ndarray, np.ndarray]:
    """For link angles `path (K, n)`: each link's distance to its nearest obstacle `(K, n)` (0
    where they meet) and that obstacle's index `(K, n)` (int).

    cap: a float, or one per entry `(K, n)`: a distance is needed exactly only below it. An
        entry's value below its cap is exact; one at or above it is a lower bound of the
        distance (at least the cap), from bounding circles: of `CHUNK` consecutive links
        together, then of each link (its midpoint, half its length), against each obstacle's.
        Those bounds cost a small part of an exact distance, so a path whose links are mostly
        far from the obstacles is measured in about the time of its joint positions.
    Rows are done in blocks, in the compiled core (`link_clearance_reference` without it).
    """
    core = kernels()
    if core is None:
        return link_clearance_reference(linkage, path, obstacles, cap)
    th, dist, which, caps, exact = _outputs(path, obstacles, cap)
    rows, n = th.shape
    if not len(obstacles):
        return dist, which
    lengths = np.ascontiguousarray(linkage.lengths, dtype=float)
    arrays = obstacles.packed.per_obstacle

    def block(lo: int, hi: int) -> None:
        core.link_clearance(th[lo:hi], lengths, caps[lo:hi], exact, *arrays, dist[lo:hi], which[lo:hi])

    for_blocks(rows, n, block)
    return dist, which


def link_clearance_reference(linkage: Linkage, path: object, obstacles: Obstacles,
                             cap: object = np.inf) -> tuple[np.ndarray, np.ndarray]:
    """`link_clearance` in numpy (the compiled core's twin): the same bounds and distances, each
    step over a block of rows at once."""
    th, dist, which, caps, exact = _outputs(path, obstacles, cap)
    rows, n = th.shape
    if not len(obstacles):
        return dist, which
    half = 0.5 * linkage.lengths
    inv = 1.0 / (linkage.lengths * linkage.lengths)  # a link's squared length is exact
    starts = np.arange(0, n, CHUNK)
    ends = np.minimum(starts + CHUNK, n)  # each chunk's last joint
    packed = obstacles.packed
    anchors, reaches = packed.anchors, packed.reaches
    width = packed.width * n if exact else n  # about the temporaries per row: of every obstacle's distances, or of the bounds

    def measure(best: np.ndarray, arg: np.ndarray, j: int, d: np.ndarray, at: tuple | slice) -> None:
        """Keep obstacle `j`'s distances `d` where they are less than `best[at]`."""
        old = best[at]
        closer = d < old
        best[at], arg[at] = np.where(closer, d, old), np.where(closer, j, arg[at])

    def block(lo: int, hi: int) -> None:
        joints = linkage.joint_positions(th[lo:hi])  # (R, n + 1, 2)
        ax, ay = joints[:, :-1, 0], joints[:, :-1, 1]
        dx, dy = joints[:, 1:, 0] - ax, joints[:, 1:, 1] - ay
        best, arg = dist[lo:hi], which[lo:hi]
        if exact and packed.count == 1:
            best[...] = _distance(ax, ay, dx, dy, inv, obstacles.items[0])
            return
        if exact:
            fx, fy, fdx, fdy = (np.ascontiguousarray(v).ravel() for v in (ax, ay, dx, dy))
            every = _all_distances(fx, fy, fdx, fdy, np.tile(inv, ax.shape[0]), packed)
            arg[...] = every.argmin(axis=0).reshape(ax.shape)
            best[...] = every.min(axis=0).reshape(ax.shape)
            return
        limit = caps[lo:hi]
        # each chunk's bounding box (its links' joints, the next chunk's first one included)
        xs, ys = joints[..., 0], joints[..., 1]
        x0 = np.minimum(np.minimum.reduceat(xs[:, :n], starts, axis=1), xs[:, ends])
        x1 = np.maximum(np.maximum.reduceat(xs[:, :n], starts, axis=1), xs[:, ends])
        y0 = np.minimum(np.minimum.reduceat(ys[:, :n], starts, axis=1), ys[:, ends])
        y1 = np.maximum(np.maximum.reduceat(ys[:, :n], starts, axis=1), ys[:, ends])
        cx, cy, radius = 0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * np.hypot(x1 - x0, y1 - y0)
        chunk_limit = np.maximum.reduceat(limit, starts, axis=1)  # (R, C)
        far = np.full(cx.shape, np.inf)  # each chunk's least lower bound over the obstacles
        far_arg = np.zeros(cx.shape, dtype=int)
        for j, (o, (ox, oy), reach) in enumerate(zip(obstacles.items, anchors, reaches, strict=True)):
            bound = np.hypot(cx - ox, cy - oy)
            bound -= radius + reach
            close = bound < chunk_limit  # these chunks' links are bounded one by one
            measure(far, far_arg, j, np.where(close, np.inf, bound), slice(None))
            r, c = np.nonzero(close)
            if not r.size:
                continue
            # the links of the near chunks: each one's own bound, and the exact distance below its cap
            r = np.repeat(r, CHUNK)
            i = (np.repeat(c * CHUNK, CHUNK).reshape(-1, CHUNK) + np.arange(CHUNK)).ravel()
            keep = i < n
            r, i = r[keep], i[keep]
            d = np.hypot(ax[r, i] + 0.5 * dx[r, i] - ox, ay[r, i] + 0.5 * dy[r, i] - oy)
            d -= half[i] + reach
            near = np.flatnonzero(d < limit[r, i])
            rn, i_n = r[near], i[near]
            seg = ax[rn, i_n], ay[rn, i_n], dx[rn, i_n], dy[rn, i_n], inv[i_n]
            if o.kind == "polygon":  # the segment's distance to the polygon's circle first
                d[near] = _point_distance(*seg, ox, oy) - reach
                within = d[near] < limit[rn, i_n]
                sx, sy, sdx, sdy, sinv = (a[within] for a in seg)
                d[near[within]] = _distance(sx, sy, sdx, sdy, sinv, o)
            else:
                d[near] = _distance(*seg, o)
            measure(best, arg, j, d, (r, i))
        spread = np.repeat(far, CHUNK, axis=1)[:, :n]
        lower = spread < best
        best[lower], arg[lower] = spread[lower], np.repeat(far_arg, CHUNK, axis=1)[:, :n][lower]

    for_blocks(rows, width, block)
    return dist, which


def _nearest_on(ax: np.ndarray, ay: np.ndarray, dx: np.ndarray, dy: np.ndarray, px: object,
                py: object) -> tuple[np.ndarray, np.ndarray]:
    """The point of each segment from `(ax, ay)` along `(dx, dy)` nearest to `(px, py)`."""
    t = np.clip(((px - ax) * dx + (py - ay) * dy) / np.maximum(dx * dx + dy * dy, 1e-300), 0.0, 1.0)
    return ax + t * dx, ay + t * dy


def closest_points(linkage: Linkage, path: object, o: Obstacle) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For link angles `path (K, n)`: each link's distance to obstacle `o` `(K, n)` and the
    closest pair, on the link and on the obstacle, `(K, n, 2)` each. Where they meet the
    distance is 0 and the pair is a point of contact."""
    th = np.atleast_2d(np.asarray(path, dtype=float))
    joints = linkage.joint_positions(th)
    ax, ay = joints[:, :-1, 0], joints[:, :-1, 1]
    dx, dy = joints[:, 1:, 0] - ax, joints[:, 1:, 1] - ay
    if o.kind != "polygon":
        (cx, cy), = o.vertices.tolist()
        qx, qy = _nearest_on(ax, ay, dx, dy, cx, cy)
        gap = np.hypot(qx - cx, qy - cy)
        scale = np.where(gap > 0, np.minimum(o.radius, gap) / np.maximum(gap, 1e-300), 0.0)
        on_link = np.stack([qx, qy], axis=-1)
        on_obstacle = np.stack([cx + scale * (qx - cx), cy + scale * (qy - cy)], axis=-1)
        return np.maximum(gap - o.radius, 0.0), on_link, on_obstacle
    best = np.full(ax.shape, np.inf)
    on_link, on_obstacle = np.zeros(ax.shape + (2,)), np.zeros(ax.shape + (2,))

    def offer(lx: np.ndarray, ly: np.ndarray, ox: np.ndarray, oy: np.ndarray) -> None:
        gap = np.hypot(lx - ox, ly - oy)
        better = gap < best
        best[better] = gap[better]
        on_link[better] = np.stack([lx, ly], axis=-1)[better]
        on_obstacle[better] = np.stack([np.broadcast_to(ox, gap.shape), np.broadcast_to(oy, gap.shape)], axis=-1)[better]

    bx, by = ax + dx, ay + dy
    for (x0, y0), (x1, y1) in zip(o.vertices.tolist(), np.roll(o.vertices, -1, axis=0).tolist(), strict=True):
        offer(*_nearest_on(ax, ay, dx, dy, x0, y0), np.asarray(x0), np.asarray(y0))
        for px, py in ((ax, ay), (bx, by)):
            ex, ey = _nearest_on(np.full_like(px, x0), np.full_like(py, y0), np.full_like(px, x1 - x0),
                                 np.full_like(py, y1 - y0), px, py)
            offer(px, py, ex, ey)
    dist = _polygon_distance(ax, ay, dx, dy, 1.0 / np.maximum(dx * dx + dy * dy, 1e-300), o.vertices)
    return np.where(dist > 0, best, 0.0), on_link, on_obstacle


def winding_numbers(linkage: Linkage, path: object, obstacles: Obstacles) -> np.ndarray:
    """The winding number `(K, m)` (int) of the closed polygon of joints `p_0 .. p_{n-1}` at each
    sample of `path (K, n)` (or `(n,)` -> `(m,)`) about each obstacle's anchor. Along a motion
    that never touches an obstacle it cannot change (obstacles.md section 3)."""
    th = np.asarray(path, dtype=float)
    single = th.ndim == 1
    th = np.atleast_2d(th)
    joints = linkage.joint_positions(th)[:, :-1]  # (K, n, 2), closed: joint n is joint 0
    out = np.zeros((th.shape[0], len(obstacles)), dtype=int)
    for j, o in enumerate(obstacles.items):
        rel = joints - o.anchor
        nxt = np.roll(rel, -1, axis=1)
        turn = np.arctan2(rel[..., 0] * nxt[..., 1] - rel[..., 1] * nxt[..., 0], np.einsum("kni,kni->kn", rel, nxt))
        out[:, j] = np.rint(turn.sum(axis=1) / (2.0 * np.pi)).astype(int)
    return out[0] if single else out
