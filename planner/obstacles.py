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

import numpy as np

from ._blocks import for_blocks
from .errors import PlannerError
from .linkage import Linkage

__all__ = ["Obstacle", "ObstacleError", "Obstacles", "link_clearance", "winding_numbers"]

#: A polygon whose hull's area is at most this fraction of its bounding box's squared size is
#: degenerate (collinear or repeated vertices).
DEGENERATE_AREA_RTOL = 1e-12
#: The kinds an obstacle may be, as a request gives them.
KINDS = ("point", "disc", "polygon")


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

    @property
    def anchor(self) -> np.ndarray:
        """A point of the obstacle `(2,)` (the centre, or the hull's vertex mean), about which a
        winding number is taken."""
        return self.vertices.mean(axis=0)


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
    area = 0.5 * float(np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1])) if hull.shape[0] >= 3 else 0.0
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

    @property
    def margin(self) -> float:
        """The distance each moving link keeps from every obstacle: clearance + link width."""
        return self.clearance + self.link_width

    @property
    def names(self) -> list[str]:
        return [o.name for o in self.items]

    def __len__(self) -> int:
        return len(self.items)


def _segment_point(a: np.ndarray, b: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Distances from points `x` to segments `[a, b]` (broadcast over leading axes, last axis 2)."""
    ab = b - a
    ax = x - a
    t = np.clip(np.einsum("...i,...i->...", ax, ab) / np.maximum(np.einsum("...i,...i->...", ab, ab), 1e-300), 0.0, 1.0)
    d = ax - t[..., None] * ab
    return np.sqrt(np.einsum("...i,...i->...", d, d))


def _segment_polygon(a: np.ndarray, b: np.ndarray, hull: np.ndarray) -> np.ndarray:
    """Distances `(R, L)` of segments `[a, b]` (`(R, L, 2)` each) to the convex polygon `hull
    (h, 2)` (counter-clockwise): 0 where they meet (no separating axis: the hull's edge normals
    and the segment's own normal), else the least vertex-to-edge distance either way."""
    v0, v1 = hull, np.roll(hull, -1, axis=0)
    edge = v1 - v0  # (h, 2)
    normal = np.stack([edge[:, 1], -edge[:, 0]], axis=-1)  # outward for a counter-clockwise hull
    side_a = np.einsum("rli,hi->rlh", a, normal) - np.einsum("hi,hi->h", v0, normal)
    side_b = np.einsum("rli,hi->rlh", b, normal) - np.einsum("hi,hi->h", v0, normal)
    by_edge = ((side_a > 0) & (side_b > 0)).any(axis=-1)  # both ends outside one edge
    ab = b - a
    cross = ab[..., None, 0] * (hull[:, 1] - a[..., None, 1]) - ab[..., None, 1] * (hull[:, 0] - a[..., None, 0])  # (R, L, h)
    by_segment = (cross > 0).all(axis=-1) | (cross < 0).all(axis=-1)  # the hull on one side of the segment's line
    meet = ~(by_edge | by_segment)
    to_vertices = _segment_point(a[..., None, :], b[..., None, :], hull).min(axis=-1)
    ends = np.minimum(_segment_point(v0, v1, a[..., None, :]).min(axis=-1), _segment_point(v0, v1, b[..., None, :]).min(axis=-1))
    return np.where(meet, 0.0, np.minimum(to_vertices, ends))


def _distances(a: np.ndarray, b: np.ndarray, obstacles: Obstacles) -> np.ndarray:
    """Distances `(R, L, m)` of segments `[a, b]` (`(R, L, 2)`) to each obstacle."""
    out = np.empty(a.shape[:2] + (len(obstacles),))
    for j, o in enumerate(obstacles.items):
        if o.kind == "polygon":
            out[..., j] = _segment_polygon(a, b, o.vertices)
        else:
            out[..., j] = np.maximum(_segment_point(a, b, o.vertices[0]) - o.radius, 0.0)
    return out


def link_clearance(linkage: Linkage, path: object, obstacles: Obstacles) -> tuple[np.ndarray, np.ndarray]:
    """For link angles `path (K, n)`: each link's distance `(K, n)` to its nearest obstacle (0
    where they meet), and that obstacle's index `(K, n)` (int). Rows are done in blocks."""
    th = np.atleast_2d(np.asarray(path, dtype=float))
    rows, n, m = th.shape[0], th.shape[1], len(obstacles)
    dist = np.full((rows, n), np.inf)
    which = np.zeros((rows, n), dtype=int)
    if not m:
        return dist, which
    width = n * (m + sum(o.vertices.shape[0] for o in obstacles.items))

    def block(lo: int, hi: int) -> None:
        joints = linkage.joint_positions(th[lo:hi])  # (R, n + 1, 2)
        d = _distances(joints[:, :-1], joints[:, 1:], obstacles)
        which[lo:hi] = np.argmin(d, axis=-1)
        dist[lo:hi] = np.take_along_axis(d, which[lo:hi, :, None], axis=-1)[..., 0]

    for_blocks(rows, width, block)
    return dist, which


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
