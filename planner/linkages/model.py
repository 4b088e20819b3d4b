"""A linkage described by joints, links and inputs (api.md, "Linkages"; linkages.md section 1),
validated once into `JointLinkage`, the value object the constructions, circuits and plans take.

Joints are named points with their drawn position: pins, ground pins, and sliders (a pin that also
runs in a straight slot of a guide, the ground or a link, along `axis` in the guide's frame as
drawn). Links are rigid bodies listing their joints (a slider running in a link's slot is listed by
that link too, but is not fixed on it). Inputs are cranks (a link's angle about one of its pins,
against another link or the ground), linear actuators (a distance between two pins, with a stroke)
and slider inputs (a slider's coordinate). Every malformed description is a `MechanismError`
naming the field.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from planner.mechanism.errors import MechanismError

from .mobility import check_mobility

__all__ = ["GROUND", "Input", "Joint", "JointLinkage", "Link", "LinkCouplerPoint"]

#: The name of the ground as a guide or a crank's reference.
GROUND = "ground"
#: Relative to the drawing's size: two drawn joints closer than this coincide, an axis shorter
#: than this is zero.
DRAWN_TOL = 1e-9


@dataclass(frozen=True)
class Joint:
    """A joint: `name`, drawn position `at` `(2,)`, fixed to the ground or not, and for a slider
    its `guide` (GROUND or a link's name) and unit `axis` `(2,)` (in the guide's frame as drawn)."""

    name: str
    at: np.ndarray
    ground: bool = False
    guide: str | None = None
    axis: np.ndarray | None = None

    @property
    def slider(self) -> bool:
        return self.guide is not None


@dataclass(frozen=True)
class Link:
    """A rigid body: its `name` and the joints it lists (fixed on it, or running in its slots)."""

    name: str
    joints: tuple[str, ...]


@dataclass(frozen=True)
class Input:
    """What is driven. `kind` "crank": the angle of `link` about joint `at` (the line from `at` to
    the link's first other fixed joint), against link `against` (its first two fixed joints) or
    GROUND (+x); "actuator": the distance between `joints[0]` and `joints[1]`, within `stroke`;
    "slider": the coordinate of slider `joints[0]`. `limits` `(lo, hi)` bound the value (a stroke,
    a joint limit), None for a crank that turns freely."""

    name: str
    kind: str
    joints: tuple[str, ...]
    link: str | None = None
    against: str = GROUND
    limits: tuple[float, float] | None = None

    @property
    def at_joint(self) -> str:
        """A crank's pivot (its first joint)."""
        return self.joints[0]


@dataclass(frozen=True)
class LinkCouplerPoint:
    """A point fixed to `link` at `along` and `normal` fractions of the vector from the link's
    first fixed joint to its second (like the single loop's coupler points)."""

    name: str
    link: str
    along: float
    normal: float


@dataclass(frozen=True, eq=False)
class JointLinkage:
    """A validated linkage: `joints`, `links`, `inputs` (tuples of the dataclasses above),
    `coupler_points`, its `mobility` (Grübler's count, equal to the constraint Jacobian's corank
    at the drawn assembly) and `size` (the drawing's diameter, the unit of its tolerances).

    Build it with `JointLinkage.of(description)` (plain data, api.md's shapes)."""

    joints: tuple[Joint, ...]
    links: tuple[Link, ...]
    inputs: tuple[Input, ...]
    coupler_points: tuple[LinkCouplerPoint, ...]
    mobility: int
    size: float

    @classmethod
    def of(cls, description: Mapping[str, Any], scale: float = 1.0) -> JointLinkage:
        """The linkage of `description` (`joints`, `links`, `inputs`, optional `joint_limits`
        keyed by input name and `coupler_points`); a crank's limits are in the request's angle
        unit, `scale` radians each. Raises MechanismError naming the field at fault."""
        return _validated(description, scale)

    # --- lookups ------------------------------------------------------------------------------

    @property
    def names(self) -> list[str]:
        return [j.name for j in self.joints]

    def index(self, name: str) -> int:
        return self._index[name]

    def link(self, name: str) -> Link:
        return self._links[name]

    def fixed(self, link: Link) -> list[str]:
        """The joints fixed on `link` (those not running in one of its slots), drawing order."""
        return [j for j in link.joints if self.joints[self.index(j)].guide != link.name]

    def links_of(self, joint: str) -> list[str]:
        """The links `joint` is fixed on."""
        return [lk.name for lk in self.links if joint in self.fixed(lk)]

    def input(self, name: str) -> Input:
        for inp in self.inputs:
            if inp.name == name:
                return inp
        raise MechanismError(f"no input {name!r}: the inputs are {[i.name for i in self.inputs]}", "goal")

    @cached_property
    def drawn(self) -> np.ndarray:
        """The drawn positions `(J, 2)` (do not modify)."""
        return np.array([j.at for j in self.joints])

    @cached_property
    def _index(self) -> dict[str, int]:
        return {j.name: k for k, j in enumerate(self.joints)}

    @cached_property
    def _links(self) -> dict[str, Link]:
        return {lk.name: lk for lk in self.links}

    def input_values(self, positions: np.ndarray) -> np.ndarray:
        """Each input's value `(K, m)` in radians or length units at joint positions `(K, J, 2)`
        (a crank's angle wrapped to (-pi, pi])."""
        X = np.asarray(positions, dtype=float)
        out = np.empty((X.shape[0], len(self.inputs)))
        for c, inp in enumerate(self.inputs):
            if inp.kind == "crank":
                out[:, c] = self.crank_angle(inp, X)
            elif inp.kind == "actuator":
                a, b = (self.index(j) for j in inp.joints)
                out[:, c] = np.hypot(*(X[:, b] - X[:, a]).T)
            else:
                out[:, c] = self.slider_coordinate(inp.joints[0], X)
        return out

    def crank_angle(self, inp: Input, X: np.ndarray) -> np.ndarray:
        """A crank's angle `(K,)` at positions `X` `(K, J, 2)` (wrapped to (-pi, pi])."""
        o = self.index(inp.at_joint)
        p = self.index(self.crank_reference(inp))
        v = X[:, p] - X[:, o]
        angle = np.arctan2(v[:, 1], v[:, 0])
        if inp.against != GROUND:
            g0, g1 = (self.index(j) for j in self.fixed(self.link(inp.against))[:2])
            w = X[:, g1] - X[:, g0]
            angle = angle - np.arctan2(w[:, 1], w[:, 0])
        return np.angle(np.exp(1j * angle))

    def crank_reference(self, inp: Input) -> str:
        """The joint that, with the crank's pivot, gives its angle: the link's first other fixed joint."""
        return next(j for j in self.fixed(self.link(inp.link)) if j != inp.at_joint)  # type: ignore[arg-type]

    def guide_frame(self, guide: str, X: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """A moving guide's frame at positions `(K, J, 2)`: its first two fixed joints (None for GROUND)."""
        if guide == GROUND:
            return None
        a, b = (self.index(j) for j in self.fixed(self.link(guide))[:2])
        return X[:, a], X[:, b]

    def slider_coordinate(self, name: str, X: np.ndarray) -> np.ndarray:
        """A slider's coordinate `(K,)`: its signed distance along its axis from its drawn position
        (in the guide's frame)."""
        origin, direction = self.slider_line(name, X)
        return np.einsum("ki,ki->k", X[:, self.index(name)] - origin, direction)

    def slider_line(self, name: str, X: np.ndarray, rates: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """A slider's slot at positions `X` `(K, J, 2)`: the point of its drawn position and its unit
        axis, each `(K, 2)` (in the guide's frame as it moves). Both are linear in the guide's
        points, so with `rates` and `X` the points' derivatives they are the slot's derivatives
        (zero on the ground)."""
        joint = self.joints[self.index(name)]
        assert joint.guide is not None and joint.axis is not None
        frame = self.guide_frame(joint.guide, X)
        if frame is None:
            shape = (X.shape[0], 2)
            if rates:
                return np.zeros(shape), np.zeros(shape)
            return np.broadcast_to(joint.at, shape), np.broadcast_to(joint.axis, shape)
        a, b = frame
        ad, bd = self.drawn[self.index(self.fixed(self.link(joint.guide))[0])], \
            self.drawn[self.index(self.fixed(self.link(joint.guide))[1])]
        local = _local(joint.at - ad, bd - ad)
        axis = _local(joint.axis, bd - ad)
        v = b - a
        origin = a + local[0] * v + local[1] * _perp(v)
        return origin, axis[0] * v + axis[1] * _perp(v)


def _perp(v: np.ndarray) -> np.ndarray:
    """`v` turned by +90 degrees (the last axis has x, y)."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def _local(p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """`(lambda, mu)` with `p = lambda v + mu perp(v)` (`p`, `v` `(2,)`)."""
    d = float(v @ v)
    return np.array([p @ v / d, p @ _perp(v) / d])


# --- validation ---------------------------------------------------------------------------------


def _point(value: object, field: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float) if isinstance(value, Sequence) else np.array([np.nan])
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise MechanismError(f"`{field}` must be a finite point [x, y], got {value!r}", field)
    return arr


def _validated(d: Mapping[str, Any], scale: float) -> JointLinkage:
    joints_in, links_in, inputs_in = d.get("joints") or [], d.get("links") or [], d.get("inputs") or []
    if len(joints_in) < 2:
        raise MechanismError(f"`mechanism.joints` must list the joints (two or more), got {len(joints_in)}", "mechanism.joints")
    joints: list[Joint] = []
    for k, j in enumerate(joints_in):
        field = f"mechanism.joints[{k}]"
        name = j.get("name")
        if not isinstance(name, str) or not name:
            raise MechanismError(f"`{field}.name` must be a non-empty string, got {name!r}", f"{field}.name")
        if name == GROUND or any(x.name == name for x in joints):
            raise MechanismError(f"`{field}.name` {name!r} is taken (joint names are distinct and not {GROUND!r})",
                                 f"{field}.name")
        at = _point(j.get("at"), f"{field}.at")
        slider = j.get("slider")
        guide = axis = None
        if slider is not None:
            guide = slider.get("guide", GROUND)
            axis = _point(slider.get("axis"), f"{field}.slider.axis")
            norm = float(np.hypot(*axis))
            if norm == 0.0 or not np.isfinite(norm):
                raise MechanismError(f"`{field}.slider.axis` of slider {name!r} is zero: give the slot's direction",
                                     f"{field}.slider.axis")
            axis = axis / norm
            if j.get("ground"):
                raise MechanismError(f"`{field}`: joint {name!r} is both a ground pin and a slider", field)
        joints.append(Joint(name, at, bool(j.get("ground", False)), guide, axis))
    names = {j.name: k for k, j in enumerate(joints)}
    size = float(np.ptp(np.array([j.at for j in joints]), axis=0).max())
    if size <= 0.0:
        raise MechanismError("`mechanism.joints` are all drawn at one point", "mechanism.joints")
    tol = DRAWN_TOL * size

    links: list[Link] = []
    for k, lk in enumerate(links_in):
        field = f"mechanism.links[{k}]"
        lname, members = lk.get("name"), list(lk.get("joints") or [])
        if not isinstance(lname, str) or not lname or lname == GROUND or lname in names or any(x.name == lname for x in links):
            raise MechanismError(f"`{field}.name` must be a new non-empty name (not a joint's, not {GROUND!r}), got {lname!r}",
                                 f"{field}.name")
        for m in members:
            if m not in names:
                raise MechanismError(f"`{field}.joints`: link {lname!r} names unknown joint {m!r} (the joints are "
                                     f"{sorted(names)})", f"{field}.joints")
        if len(set(members)) != len(members):
            raise MechanismError(f"`{field}.joints` lists a joint twice: {members}", f"{field}.joints")
        if len(members) < 2:
            raise MechanismError(f"`{field}`: link {lname!r} has {len(members)} joint (a link carries two or more)",
                                 f"{field}.joints")
        links.append(Link(lname, tuple(members)))
    if not links:
        raise MechanismError("`mechanism.links` must list the links", "mechanism.links")
    by_name = {lk.name: lk for lk in links}
    for k, j in enumerate(joints):
        if j.guide is not None and j.guide != GROUND:
            if j.guide not in by_name:
                raise MechanismError(f"`mechanism.joints[{k}].slider.guide`: slider {j.name!r} runs in unknown link "
                                     f"{j.guide!r} (a link's name or {GROUND!r})", f"mechanism.joints[{k}].slider.guide")
            if j.name not in by_name[j.guide].joints:
                by_name[j.guide] = Link(j.guide, (*by_name[j.guide].joints, j.name))
    links = [by_name[lk.name] for lk in links]
    for k, lk in enumerate(links):
        fixed = [m for m in lk.joints if joints[names[m]].guide != lk.name]
        if len(fixed) < 2 and not (len(fixed) == 1 and any(joints[names[m]].guide == lk.name for m in lk.joints)):
            raise MechanismError(f"`mechanism.links[{k}]`: link {lk.name!r} has fewer than two joints fixed on it",
                                 f"mechanism.links[{k}].joints")
        pts = np.array([joints[names[m]].at for m in fixed])
        if len(fixed) >= 2 and np.hypot(*(pts[1] - pts[0])) <= tol:
            raise MechanismError(f"`mechanism.links[{k}]`: link {lk.name!r}'s first two joints {fixed[:2]} are drawn at "
                                 "one point (they give the link's frame)", f"mechanism.links[{k}].joints")
    fixed_on = {m for lk in links for m in lk.joints if joints[names[m]].guide != lk.name}
    for k, j in enumerate(joints):
        if j.name not in fixed_on and not j.ground:  # a ground pin may only anchor an actuator
            raise MechanismError(f"`mechanism.joints[{k}]`: joint {j.name!r} is fixed on no link (a slider is fixed on "
                                 "a link besides running in its guide)", f"mechanism.joints[{k}]")

    inputs = [_input(inp, k, names, by_name, joints, scale, d.get("joint_limits") or {}) for k, inp in enumerate(inputs_in)]
    if len({i.name for i in inputs}) != len(inputs):
        raise MechanismError("`mechanism.inputs` names must be distinct", "mechanism.inputs")
    cps = []
    for k, cp in enumerate(d.get("coupler_points") or []):
        if cp.get("link") not in by_name:
            raise MechanismError(f"`mechanism.coupler_points[{k}].link` must name a link, got {cp.get('link')!r}",
                                 f"mechanism.coupler_points[{k}].link")
        cps.append(LinkCouplerPoint(str(cp["name"]), cp["link"], float(cp.get("along", 0.0)), float(cp.get("normal", 0.0))))
    linkage = JointLinkage(tuple(joints), tuple(links), tuple(inputs), tuple(cps), 0, size)
    return JointLinkage(linkage.joints, linkage.links, linkage.inputs, linkage.coupler_points,
                        check_mobility(linkage), size)


def _input(inp: Mapping[str, Any], k: int, names: dict[str, int], links: dict[str, Link], joints: list[Joint],
           scale: float, limits_by_name: Mapping[str, Any]) -> Input:
    field = f"mechanism.inputs[{k}]"
    name = inp.get("name")
    if not isinstance(name, str) or not name:
        raise MechanismError(f"`{field}.name` must be a non-empty string, got {name!r}", f"{field}.name")
    kinds = [key for key in ("crank", "actuator", "slider") if inp.get(key) is not None]
    if len(kinds) != 1:
        raise MechanismError(f"`{field}` must give exactly one of `crank`, `actuator` and `slider`, got {sorted(inp)}", field)
    kind = kinds[0]
    limits = limits_by_name.get(name)
    if kind == "crank":
        link, at, against = inp["crank"], inp.get("at"), inp.get("against", GROUND)
        if link not in links:
            raise MechanismError(f"`{field}.crank` must name a link, got {link!r}", f"{field}.crank")
        if at not in links[link].joints or joints[names[at]].guide == link:
            raise MechanismError(f"`{field}.at` must be a joint fixed on link {link!r} ({list(links[link].joints)}), got "
                                 f"{at!r}", f"{field}.at")
        if against != GROUND and (against not in links or against == link):
            raise MechanismError(f"`{field}.against` must be another link or {GROUND!r}, got {against!r}", f"{field}.against")
        if against == GROUND and not joints[names[at]].ground:
            raise MechanismError(f"`{field}.at`: a crank against the ground turns about a ground pin; {at!r} is not one",
                                 f"{field}.at")
        if against != GROUND and at not in links[against].joints:
            raise MechanismError(f"`{field}.at`: the crank's pin {at!r} must join {link!r} and {against!r}", f"{field}.at")
        lim = None if limits is None else (float(limits[0]) * scale, float(limits[1]) * scale)
        return Input(name, kind, (at,), link, against, _ordered(lim, f"mechanism.joint_limits.{name}"))
    if kind == "actuator":
        pair = list(inp["actuator"])
        if len(pair) != 2 or any(p not in names for p in pair) or pair[0] == pair[1]:
            raise MechanismError(f"`{field}.actuator` must name two distinct joints, got {pair!r}", f"{field}.actuator")
        stroke = inp.get("stroke")
        if stroke is None:
            raise MechanismError(f"`{field}.stroke` [min, max] is required for actuator {name!r}", f"{field}.stroke")
        lo, hi = _ordered((float(stroke[0]), float(stroke[1])), f"{field}.stroke")  # type: ignore[misc]
        if lo < 0:
            raise MechanismError(f"`{field}.stroke` must be non-negative lengths, got {stroke!r}", f"{field}.stroke")
        drawn = float(np.hypot(*(joints[names[pair[1]]].at - joints[names[pair[0]]].at)))
        if not lo <= drawn <= hi:
            raise MechanismError(f"`{field}`: actuator {name!r} is drawn {drawn:.6g} long, outside its stroke "
                                 f"[{lo:.6g}, {hi:.6g}]: the drawing does not close", f"{field}.stroke")
        return Input(name, kind, (pair[0], pair[1]), limits=(lo, hi))
    slider = inp["slider"]
    if slider not in names or joints[names[slider]].guide is None:
        raise MechanismError(f"`{field}.slider` must name a slider joint, got {slider!r}", f"{field}.slider")
    lim = None if limits is None else (float(limits[0]), float(limits[1]))
    return Input(name, kind, (slider,), limits=_ordered(lim, f"mechanism.joint_limits.{name}"))


def _ordered(lim: tuple[float, float] | None, field: str) -> tuple[float, float] | None:
    if lim is not None and not (np.isfinite(lim[0]) and np.isfinite(lim[1]) and lim[0] < lim[1]):
        raise MechanismError(f"`{field}` must be [lo, hi] with lo < hi, got {list(lim)}", field)
    return lim
