"""Positions of a linkage, one construction at a time (linkages.md section 2): the order of steps
found once per linkage (an Assur decomposition into ground, crank, slider-input, rigid, RRR, RRP
and RPR steps), then evaluated in closed form, vectorised over samples, for floats or for
interval enclosures (`planner.linkages.interval.Box`) alike.

A link with two sliders in parallel slots of one guide translates along them (its angle is the
guide's): a `translate` step gives it a frame once one of those sliders is known, and a `pp` step
(the PRP and RPP dyads, one solution) finds that slider where the link meets a second line: a
slot of another known body that one of its joints runs in (PRP), or its own slot through a known
pin that runs in it (RPP, a Scotch yoke). The two lines must not be parallel: `guards` encloses
each such step's cross product of their directions, which the circuits and the grid certify away
from zero where it can change.

A two-solution step has a sign `sigma = +-1` (the orientation of its triangle, taken from the
drawing) and a discriminant `Delta`: it is feasible where `Delta >= 0`, and its two solutions
coincide where `Delta = 0` (a dead point, the links of the dyad in line).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from planner import core
from planner.mechanism.errors import MechanismError

from .interval import Box, cos, mul_bounds, reciprocal, sin, sqrt0
from .model import GROUND, JointLinkage
from .program import compile_steps

__all__ = ["Construction", "Step"]

#: Most two-solution steps in one linkage: the circuits enumerate every sign vector (2^this).
MAX_SIGNED_STEPS = 10


@dataclass(frozen=True)
class Step:
    """One construction: `kind`, the points it `places` and `uses` (indices into the point table:
    the joints, then virtual frame points), its constants, its sign's index (`sign`, -1 for one
    solution), its input's index (`input`, -1 for none), and for a dyad the joint it places and
    the links that line up at its dead point."""

    kind: str
    places: tuple[int, ...]
    uses: tuple[int, ...]
    consts: tuple[Any, ...] = ()
    sign: int = -1
    input: int = -1
    joint: str = ""
    links: tuple[str, ...] = ()


def link_diameter(linkage: JointLinkage, link: str) -> float:
    """A link's largest distance between two of its joints (as drawn)."""
    pts = np.array([linkage.joints[linkage.index(j)].at for j in linkage.link(link).joints])
    return float(np.max(np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))))


def _perp(v):
    return (-v[1], v[0])


def _local(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """`(lambda, mu)` with `p - a = lambda (b - a) + mu perp(b - a)`."""
    v = b - a
    d = float(v @ v)
    w = p - a
    return float(w @ v / d), float(-w[0] * v[1] + w[1] * v[0]) / d


class Construction:
    """The order of steps that places every joint of `linkage` from its inputs, and their
    evaluation. `points`: joints then virtual points (`(P, 2)` drawn), `steps`, `drawn_signs`
    `(m,)`, `ancestors[k]`: the sign indices step k's discriminant depends on, `frames[link]`:
    the two points that give each link's angle."""

    def __init__(self, linkage: JointLinkage) -> None:
        self.linkage = linkage
        self.steps: list[Step] = []
        self.points: list[np.ndarray] = [j.at.copy() for j in linkage.joints]
        self.frames: dict[str, tuple[int, int]] = {}
        self._decompose()
        self.signed = [s for s in self.steps if s.sign >= 0]
        if len(self.signed) > MAX_SIGNED_STEPS:
            raise MechanismError(f"`mechanism`: {len(self.signed)} two-solution steps, more than the "
                                 f"{MAX_SIGNED_STEPS} whose assemblies nbar enumerates", "mechanism.links")
        self.drawn_points = np.array(self.points)
        #: The longest link (its largest distance between two joints): the unit of length steps.
        self.longest = max(link_diameter(linkage, lk.name) for lk in linkage.links)
        self.ancestors = self._ancestors()
        self.drawn_signs = self._drawn_signs()

    # --- the decomposition --------------------------------------------------------------------

    def _decompose(self) -> None:
        L = self.linkage
        known: set[int] = set()
        body_known: set[str] = set()
        for k, j in enumerate(L.joints):
            if j.ground:
                self.steps.append(Step("ground", (k,), ()))
                known.add(k)
        fixed = {lk.name: [L.index(j) for j in L.fixed(lk)] for lk in L.links}
        n_joints = len(L.joints)
        while len(known & set(range(n_joints))) < n_joints or len(body_known) < len(L.links):
            if self._rigid(fixed, known, body_known) or self._inputs(fixed, known, body_known) \
                    or self._translate(fixed, known, body_known) or self._rrp(fixed, known, body_known) \
                    or self._rrr(fixed, known, body_known) or self._rpr(fixed, known, body_known) \
                    or self._pp(fixed, known, body_known):
                continue
            left = [L.joints[k].name for k in range(n_joints) if k not in known]
            bodies = [lk.name for lk in L.links if lk.name not in body_known]
            raise MechanismError(f"`mechanism`: the joints {left} (links {bodies}) form a part that no dyad construction "
                                 "places: an Assur group of higher class, such as a triad, which nbar does not solve yet",
                                 "mechanism.links")

    def _translating(self, lk_name: str, fixed, body_known) -> tuple[str, list[int]] | None:
        """A link's guide and its sliders in parallel slots of that known guide (at least two), if it
        translates on one."""
        L = self.linkage
        by_guide: dict[str, list[int]] = {}
        for k in fixed[lk_name]:
            j = L.joints[k]
            if j.guide is not None and j.guide != lk_name and self._guide(j.guide, body_known) is not False:
                by_guide.setdefault(j.guide, []).append(k)
        for guide, ks in by_guide.items():
            axis = L.joints[ks[0]].axis
            parallel = [k for k in ks if abs(float(axis[0] * L.joints[k].axis[1] - axis[1] * L.joints[k].axis[0])) <= 1e-9]  # type: ignore[index]
            if len(parallel) >= 2:
                return guide, parallel
        return None

    def _translate(self, fixed, known, body_known) -> bool:
        """A link that translates on a known guide, one of whose sliders there is known: its frame
        (that slider and a virtual point a longest link along the slot)."""
        L = self.linkage
        for lk in L.links:
            if lk.name in body_known or lk.name in self.frames:
                continue
            moving = self._translating(lk.name, fixed, body_known)
            if moving is None:
                continue
            d = next((k for k in moving[1] if k in known), None)
            if d is None:
                continue
            consts, uses = self._line(d, body_known)  # type: ignore[misc]
            ell = L.size
            f = len(self.points)
            self.points.append(self.points[d] + ell * L.joints[d].axis)  # type: ignore[operator]
            self.steps.append(Step("translate", (f,), (d, *uses), (ell, consts)))
            self.frames[lk.name] = (d, f)
            known.add(f)
            return True
        return False

    def _pp(self, fixed, known, body_known) -> bool:
        """A PRP or RPP dyad: a link that translates on a known guide, none of its joints known,
        meeting a second known line (see the module's docstring)."""
        L = self.linkage
        for lk in L.links:
            if lk.name in body_known or lk.name in self.frames or any(k in known for k in fixed[lk.name]):
                continue
            moving = self._translating(lk.name, fixed, body_known)
            if moving is None:
                continue
            guide, sliders = moving
            d = sliders[0]
            axis = L.joints[d].axis
            assert axis is not None
            found = None
            for k in fixed[lk.name]:  # PRP: a joint of the link runs in a slot of another known body
                j = L.joints[k]
                if j.guide is not None and j.guide != guide and self._guide(j.guide, body_known) is not False:
                    found = ("line", k, j.axis)
                    break
            if found is None:  # RPP: a known pin runs in the link's own slot
                for k in known:
                    j = L.joints[k] if k < len(L.joints) else None
                    if j is not None and j.guide == lk.name:
                        found = ("point", k, j.axis)
                        break
            if found is None:
                continue
            mode, k, e2 = found  # not parallel to the track as drawn: the mobility's rank check refuses that
            line_d, uses_d = self._line(d, body_known)  # type: ignore[misc]
            w = self.points[k] - self.points[d]
            along = (float(w @ axis), float(-w[0] * axis[1] + w[1] * axis[0]))
            if mode == "line":
                line_k, uses_k = self._line(k, body_known)  # type: ignore[misc]
                second: tuple = ("line", line_k)
            else:
                uses_k = (k,)
                second = ("point", (float(e2 @ axis), float(-e2[0] * axis[1] + e2[1] * axis[0])))
            self.steps.append(Step("pp", (d,), (*uses_d, *uses_k), (line_d, len(uses_d), along, second),
                                   joint=L.joints[k].name, links=(lk.name, str(guide))))
            known.add(d)
            return True
        return False

    def _rigid(self, fixed, known, body_known) -> bool:
        for lk in self.linkage.links:
            if lk.name in body_known:
                continue
            have = [k for k in fixed[lk.name] if k in known]
            frame = self.frames.get(lk.name)
            if frame is None and len(have) >= 2:
                a, b = have[:2]
            elif frame is not None:
                a, b = frame
            else:
                continue
            pa, pb = self.points[a], self.points[b]
            for k in fixed[lk.name]:
                if k not in known:
                    self.steps.append(Step("rigid", (k,), (a, b), _local(self.points[k], pa, pb)))
                    known.add(k)
            self.frames.setdefault(lk.name, (a, b))
            body_known.add(lk.name)
            return True
        return False

    def _guide(self, name: str, body_known: set[str]) -> tuple[int, int] | None | bool:
        """A guide's frame points (None for the ground), False while it is not known."""
        if name == GROUND:
            return None
        return self.frames[name] if name in body_known else False

    def _line(self, joint: int, body_known: set[str]) -> tuple[tuple, tuple[int, ...]] | None:
        """A slider's slot as constants and the points they use, None while its guide is not known."""
        j = self.linkage.joints[joint]
        frame = self._guide(j.guide, body_known)  # type: ignore[arg-type]
        if frame is False:
            return None
        if frame is None:
            return ("ground", tuple(j.at), tuple(j.axis)), ()  # type: ignore[arg-type]
        a, b = frame  # type: ignore[misc]
        pa, pb = self.points[a], self.points[b]
        q = _local(j.at, pa, pb)
        e = _local(pa + j.axis, pa, pb)
        return ("link", q, e), (a, b)

    def _inputs(self, fixed, known, body_known) -> bool:
        L = self.linkage
        for c, inp in enumerate(L.inputs):
            if inp.kind == "crank":
                o, ref = L.index(inp.at_joint), L.index(L.crank_reference(inp))
                if ref in known or o not in known:
                    continue
                against = self._guide(inp.against, body_known)
                if against is False:
                    continue
                r = float(np.hypot(*(self.points[ref] - self.points[o])))
                uses = (o,) if against is None else (o, *against)  # type: ignore[misc]
                scale = 1.0 if against is None else float(np.hypot(*(self.points[against[1]] - self.points[against[0]])))  # type: ignore[index]
                self.steps.append(Step("crank", (ref,), uses, (r, scale), input=c))
                known.add(ref)
                return True
            if inp.kind == "slider":
                k = L.index(inp.joints[0])
                line = None if k in known else self._line(k, body_known)
                if line is None:
                    continue
                consts, uses = line
                self.steps.append(Step("slider", (k,), uses, consts, input=c))
                known.add(k)
                return True
        return False

    def _arms(self, c: int, fixed, known, body_known) -> list[tuple[int, Any, str]]:  # distance: float or ("input", i)
        """Ways point `c` is held at a distance from a known point: `(a, distance or input, source)`
        through a link not yet known with exactly one known fixed point, or an actuator."""
        L = self.linkage
        out: list[tuple[int, Any, str]] = []
        for lk in L.links:
            if lk.name in body_known or c not in fixed[lk.name]:
                continue
            have = [k for k in fixed[lk.name] if k in known]
            if len(have) == 1:
                a = have[0]
                out.append((a, float(np.hypot(*(self.points[c] - self.points[a]))), lk.name))
        for i, inp in enumerate(L.inputs):
            if inp.kind == "actuator":
                p, q = (L.index(j) for j in inp.joints)
                if c in (p, q):
                    a = q if c == p else p
                    if a in known:
                        out.append((a, ("input", i), inp.name))
        return out

    def _rrr(self, fixed, known, body_known) -> bool:
        L = self.linkage
        for c in range(len(L.joints)):
            j = L.joints[c]
            if c in known or (j.guide is not None and self._guide(j.guide, body_known) is not False):
                continue
            arms = self._arms(c, fixed, known, body_known)
            for x in range(len(arms)):
                for y in range(x + 1, len(arms)):
                    (a, da, sa), (b, db, sb) = arms[x], arms[y]
                    if sa == sb or np.hypot(*(self.points[a] - self.points[b])) <= 1e-9 * L.size:
                        continue
                    inp = -1
                    if isinstance(db, tuple):
                        (a, da, sa), (b, db, sb) = (b, db, sb), (a, da, sa)
                    if isinstance(da, tuple):
                        inp = da[1]
                    if isinstance(db, tuple):
                        continue  # two actuators on one point: not a dyad nbar places
                    self.steps.append(Step("rrr", (c,), (a, b), (da if inp < 0 else 0.0, db), sign=len(self._signs()),
                                           input=inp, joint=j.name, links=(sa, sb)))
                    known.add(c)
                    return True
        return False

    def _rrp(self, fixed, known, body_known) -> bool:
        L = self.linkage
        for c, j in enumerate(L.joints):
            if c in known or j.guide is None:
                continue
            line = self._line(c, body_known)
            if line is None:
                continue
            arms = [arm for arm in self._arms(c, fixed, known, body_known) if not isinstance(arm[1], tuple)]
            if not arms:
                continue
            a, da, sa = arms[0]
            consts, uses = line
            self.steps.append(Step("rrp", (c,), (a, *uses), (da, consts), sign=len(self._signs()), joint=j.name,
                                   links=(sa, str(j.guide))))
            known.add(c)
            return True
        return False

    def _rpr(self, fixed, known, body_known) -> bool:
        L = self.linkage
        for lk in L.links:
            if lk.name in body_known:
                continue
            have = [k for k in fixed[lk.name] if k in known]
            sliders = [L.index(m) for m in lk.joints if L.joints[L.index(m)].guide == lk.name and L.index(m) in known]
            if len(have) != 1 or not sliders:
                continue
            b, a = have[0], sliders[0]
            j = L.joints[a]
            axis = j.axis
            w = self.points[a] - self.points[b]
            e = float(-axis[1] * w[0] + axis[0] * w[1])  # type: ignore[index]
            ell = L.size
            f = len(self.points)
            self.points.append(self.points[b] + ell * axis)  # type: ignore[operator]
            self.steps.append(Step("rpr", (f,), (b, a), (e, ell), sign=len(self._signs()), joint=j.name,
                                   links=(lk.name, *L.links_of(j.name)[:1])))
            self.frames[lk.name] = (b, f)  # the rigid step places the rest from (b, f)
            known.add(f)
            return True
        return False

    def angle_points(self, link: str) -> tuple[int, int]:
        """The two points whose line gives `link`'s angle: its first two fixed joints, or for a slot
        link fixed at one joint, that joint and its slot's frame point."""
        fixed = [self.linkage.index(j) for j in self.linkage.fixed(self.linkage.link(link))]
        return (fixed[0], fixed[1]) if len(fixed) >= 2 else self.frames[link]

    def _signs(self) -> list[Step]:
        return [s for s in self.steps if s.sign >= 0]

    def _ancestors(self) -> list[tuple[int, ...]]:
        """Per signed step, the sign indices its discriminant depends on (upstream signed steps)."""
        placed_by: dict[int, int] = {}
        for i, s in enumerate(self.steps):
            for p in s.places:
                placed_by[p] = i
        memo: dict[int, frozenset[int]] = {}

        def up(i: int) -> frozenset[int]:
            if i not in memo:
                out: set[int] = set()
                for p in self.steps[i].uses:
                    k = placed_by[p]
                    out |= up(k)
                    if self.steps[k].sign >= 0:
                        out.add(self.steps[k].sign)
                memo[i] = frozenset(out)
            return memo[i]

        return [tuple(sorted(up(self.steps.index(s)))) for s in self.signed]

    def _drawn_signs(self) -> np.ndarray:
        """The drawing's sign of each two-solution step; MechanismError where a dyad is drawn flat."""
        signs, flat = self.signs_at(self.drawn_points[None])
        for s in self.signed:
            if flat[0, s.sign]:
                raise MechanismError(f"`mechanism.joints`: joint {s.joint!r} is drawn with its links {list(s.links)} in "
                                     "line (a dead point), so its assembly is not determined: draw it off the toggle",
                                     "mechanism.joints")
        return signs[0]

    def orientations(self, X: np.ndarray) -> np.ndarray:
        """Each signed step's orientation quantity `(K, m)` at points `X` `(K, P, 2)` (joints and
        virtual points): a cross product for RRR (its sign is sigma), the slider's offset from the
        foot of the pin on its slot for RRP, the slider's position along the slot for RPR; each
        divided by its scale, so 0 means in line."""
        out = np.empty((X.shape[0], len(self.signed)))
        for s in self.signed:
            c = X[:, s.places[0]]
            if s.kind == "rrr":
                a, b = X[:, s.uses[0]], X[:, s.uses[1]]
                v, w = b - a, c - a
                value = v[:, 0] * w[:, 1] - v[:, 1] * w[:, 0]
                scale = np.hypot(*v.T) * np.hypot(*w.T)
            elif s.kind == "rrp":
                a = X[:, s.uses[0]]
                q, e = self._slot(s, X)
                value = np.einsum("ki,ki->k", c - a, e)
                scale = np.hypot(*(c - a).T)
            else:
                b, a = X[:, s.uses[0]], X[:, s.uses[1]]
                axis = (c - b) / s.consts[1]
                value = np.einsum("ki,ki->k", a - b, axis)
                scale = np.hypot(*(a - b).T)
            with np.errstate(invalid="ignore", divide="ignore"):
                out[:, s.sign] = np.where(scale > 0, value / scale, 0.0)
        return out

    def signs_at(self, X: np.ndarray, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
        """The sign vectors `(K, m)` at points `X` `(K, P, 2)`, and where a step is in line `(K, m)`."""
        o = self.orientations(X)
        return np.where(o < 0, -1.0, 1.0), np.abs(o) <= tol

    def _slot(self, s: Step, X):
        """A rrp step's slot point and unit direction over samples (`X` indexable by point)."""
        kind, q, e = s.consts[1]
        if kind == "ground":
            return np.asarray(q)[None], np.asarray(e)[None]
        a, b = X[:, s.uses[1]], X[:, s.uses[2]]
        v = b - a
        pv = np.stack([-v[:, 1], v[:, 0]], axis=1)
        return a + q[0] * v + q[1] * pv, e[0] * v + e[1] * pv

    # --- evaluation ---------------------------------------------------------------------------

    def evaluate(self, inputs: Sequence[Any], signs: Any, ops: Ops, keep: Sequence[Any] | None = None,
                 centre: tuple[Sequence[Box], np.ndarray] | None = None) -> tuple[list, list]:
        """The points (a list of (x, y) per point, each an array or Box) and the discriminants
        (per signed step) for input values `inputs` (one per input) and `signs` (per signed step,
        arrays that broadcast with the inputs). `keep` (floats only): per signed step, 1 or 0 per
        sample; 0 holds the step at its dead point (its root's square root taken as 0, so both of
        its signs give the same point there). `centre` (Boxes only): the inputs at the middle of
        the parameter's interval and that interval's half-width `r`; every point and discriminant
        is then intersected with its mean-value form about the middle (the middle's enclosure plus
        its derivative's times `[-r, r]`), step by step, which keeps a chain of dyads from
        widening the later steps' enclosures."""
        pts: list[Any] = [None] * len(self.points)
        deltas: list[Any] = [None] * len(self.signed)
        if centre is None:
            for s in self.steps:
                self._step(s, inputs, signs, ops, keep, pts, deltas)
            return pts, deltas
        mid_inputs, r = centre
        mid_pts: list[Any] = [None] * len(self.points)
        mid_deltas: list[Any] = [None] * len(self.signed)
        for s in self.steps:
            self._step(s, mid_inputs, signs, ops, None, mid_pts, mid_deltas)

            def tight(value: Any, index: int, point: bool) -> Any:
                ref = mid_pts[index] if point else mid_deltas[index]
                return tuple(_centred(v, c, r) for v, c in zip(value, ref, strict=True)) if point \
                    else _centred(value, ref, r)

            self._step(s, inputs, signs, ops, None, pts, deltas, tight)
        return pts, deltas

    def _step(self, s: Step, inputs: Sequence[Any], signs: Any, ops: Ops, keep: Sequence[Any] | None, pts: list,
              deltas: list, tight: Callable[[Any, int, bool], Any] | None = None) -> None:
        """Step `s` of `evaluate`: its points into `pts`, its discriminant into `deltas`; `tight`
        (value, index, is a point) tightens each before later steps use it."""
        k = s.kind
        if k == "ground":
            x, y = self.points[s.places[0]]
            pts[s.places[0]] = (x + ops.zero, y + ops.zero)
            return
        if k == "rigid":
            (ax, ay), (bx, by) = pts[s.uses[0]], pts[s.uses[1]]
            lam, mu = s.consts
            vx, vy = bx - ax, by - ay
            out = (ax + vx * lam - vy * mu, ay + vy * lam + vx * mu)
        elif k == "crank":
            u = inputs[s.input]
            cu, su = ops.cos(u), ops.sin(u)
            ox, oy = pts[s.uses[0]]
            r, scale = s.consts
            if len(s.uses) == 1:
                out = (ox + cu * r, oy + su * r)
            else:
                (gx, gy), (hx, hy) = pts[s.uses[1]], pts[s.uses[2]]
                f = r / scale
                vx, vy = (hx - gx) * f, (hy - gy) * f
                out = (ox + cu * vx - su * vy, oy + cu * vy + su * vx)
        elif k == "slider":
            (qx, qy), (ex, ey) = self._line_of(s.consts, s.uses, pts, ops)
            u = inputs[s.input]
            out = (qx + ex * u, qy + ey * u)
        elif k == "translate":
            ell, line = s.consts
            dx, dy = pts[s.uses[0]]
            _, (ex, ey) = self._line_of(line, s.uses[1:], pts, ops)
            out = (dx + ex * ell, dy + ey * ell)
        elif k == "pp":
            (qx, qy), (ex, ey), (px, py), (fx, fy) = self._pp_lines(s, pts, ops)
            alpha, beta = s.consts[2]
            wx, wy = ex * alpha - ey * beta, ey * alpha + ex * beta
            num = (px - qx - wx) * fy - (py - qy - wy) * fx
            t = num * ops.inv(ex * fy - ey * fx)
            out = (qx + ex * t, qy + ey * t)
        else:
            sign = signs[s.sign] if keep is None else signs[s.sign] * keep[s.sign]
            if k == "rrr":
                (ax, ay), (bx, by) = pts[s.uses[0]], pts[s.uses[1]]
                a2 = ops.sqr(inputs[s.input]) if s.input >= 0 else s.consts[0] ** 2
                b2 = s.consts[1] ** 2
                vx, vy = bx - ax, by - ay
                d2 = ops.sqr(vx) + ops.sqr(vy)
                kk = d2 + (a2 - b2)
                delta = d2 * (4.0 * a2) - ops.sqr(kk)
                if tight is not None:
                    delta = tight(delta, s.sign, False)
                deltas[s.sign] = delta
                h = ops.sqrt0(delta) * sign
                inv = ops.inv(d2 * 2.0)
                out = (ax + (kk * vx - h * vy) * inv, ay + (kk * vy + h * vx) * inv)
            elif k == "rrp":
                ax, ay = pts[s.uses[0]]
                (qx, qy), (ex, ey) = self._line_of(s.consts[1], s.uses[1:], pts, ops)
                wx, wy = ax - qx, ay - qy
                p = wx * ex + wy * ey
                c = wx * ey - wy * ex
                delta = s.consts[0] ** 2 - ops.sqr(c)
                if tight is not None:
                    delta = tight(delta, s.sign, False)
                deltas[s.sign] = delta
                t = p + ops.sqrt0(delta) * sign
                out = (qx + ex * t, qy + ey * t)
            else:  # rpr
                (bx, by), (ax, ay) = pts[s.uses[0]], pts[s.uses[1]]
                e, ell = s.consts
                vx, vy = ax - bx, ay - by
                r2 = ops.sqr(vx) + ops.sqr(vy)
                delta = r2 - e * e
                if tight is not None:
                    delta = tight(delta, s.sign, False)
                deltas[s.sign] = delta
                sa = ops.sqrt0(delta) * sign
                inv = ops.inv(r2) * ell
                out = (bx + (sa * vx + vy * e) * inv, by + (sa * vy - vx * e) * inv)
        pts[s.places[0]] = out if tight is None else tight(out, s.places[0], True)

    def _pp_lines(self, s: Step, pts, ops):
        """A pp step's lines: the translating link's track (point, direction) and the second line
        (point, direction) it meets."""
        line_d, n, _, second = s.consts
        q, e = self._line_of(line_d, s.uses[:n], pts, ops)
        if second[0] == "line":
            p, f = self._line_of(second[1], s.uses[n:], pts, ops)
        else:
            gamma, delta = second[1]
            p = pts[s.uses[n]]
            f = (e[0] * gamma - e[1] * delta, e[1] * gamma + e[0] * delta)
        return q, e, p, f

    @property
    def guarded(self) -> list[Step]:
        """The pp steps whose two lines can turn against each other (on different moving bodies):
        where their directions' cross product reaches 0 the link runs off to infinity."""
        out = []
        for s in self.steps:
            if s.kind == "pp" and s.consts[3][0] == "line":
                g1, g2 = s.consts[0][0], s.consts[3][1][0]
                n = s.consts[1]
                if not (g1 == g2 == "ground" or (g1 == g2 == "link" and s.uses[:n] == s.uses[n:])):
                    out.append(s)
        return out

    def guards(self, pts, ops) -> list:
        """Per guarded step (`guarded`), the cross product of its lines' directions at evaluated
        points `pts` (from `evaluate`, floats or Boxes)."""
        out = []
        for s in self.guarded:
            _, (ex, ey), _, (fx, fy) = self._pp_lines(s, pts, ops)
            out.append(ex * fy - ey * fx)
        return out

    @staticmethod
    def _line_of(consts, uses, pts, ops):
        kind, q, e = consts
        if kind == "ground":
            return (q[0] + ops.zero, q[1] + ops.zero), (e[0], e[1])
        (ax, ay), (bx, by) = pts[uses[0]], pts[uses[1]]
        vx, vy = bx - ax, by - ay
        return (ax + vx * q[0] - vy * q[1], ay + vy * q[0] + vx * q[1]), (vx * e[0] - vy * e[1], vy * e[0] + vx * e[1])

    @cached_property
    def program(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The steps compiled for the compiled core (`program.compile_steps`)."""
        return compile_steps(self.steps, self.drawn_points)

    def positions(self, inputs: np.ndarray, signs: np.ndarray | None = None, flat: int = -1,
                  keep: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Every point `(K, P, 2)` (joints first, in the linkage's order) and every signed step's
        discriminant `(K, m)` for input values `inputs` `(K, a)` (radians, lengths) and `signs`
        `(m,)` or `(K, m)` (default the drawing's). Where a discriminant is negative the step's
        square root is taken as 0 (check `Delta >= 0`). `flat`: a signed step held in line at every
        sample (at its dead point); `keep` `(K, m)`: 0 where a step is held in line at a sample.
        The compiled core's loop where it is built (`planner.core`), else `positions_reference`."""
        kernels = core.kernels()
        if kernels is None:
            return self.positions_reference(inputs, signs, flat, keep)
        u = np.atleast_2d(np.asarray(inputs, dtype=float))
        K, m = u.shape[0], len(self.signed)
        sg = self.drawn_signs if signs is None else np.asarray(signs, dtype=float)
        per_sample = np.broadcast_to(sg, (K, m))  # a view: the kernel reads any strides
        if flat >= 0 or keep is not None:
            held = np.ones((K, m)) if keep is None else np.array(keep, dtype=float)
            if flat >= 0:
                held[:, flat] = 0.0
            per_sample = per_sample * held
        X = np.empty((K, len(self.points), 2))
        D = np.empty((K, m))
        kinds, ints, reals = self.program
        kernels.linkage_positions(kinds, ints, reals, u, per_sample, X, D)
        return X, D

    def positions_reference(self, inputs: np.ndarray, signs: np.ndarray | None = None, flat: int = -1,
                            keep: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """`positions` by numpy (`evaluate` on float arrays): the compiled core's twin."""
        u = np.atleast_2d(np.asarray(inputs, dtype=float))
        sg = self.drawn_signs if signs is None else np.asarray(signs, dtype=float)
        sg = np.broadcast_to(sg, (u.shape[0], len(self.signed))) if sg.ndim == 2 else sg
        cols = [sg[:, i] if sg.ndim == 2 else float(sg[i]) for i in range(len(self.signed))]
        if flat >= 0:
            keep = np.ones((u.shape[0], len(self.signed)))
            keep[:, flat] = 0.0
        held = None if keep is None else [keep[:, i] for i in range(len(self.signed))]
        pts, deltas = self.evaluate([u[:, i] for i in range(u.shape[1])], cols, FLOAT, held)
        X = np.empty((len(pts), 2, u.shape[0]))  # filled row by row (contiguous), returned as (K, P, 2)
        for k, (x, y) in enumerate(pts):
            X[k, 0], X[k, 1] = x, y
        X = X.transpose(2, 0, 1)
        D = np.column_stack([np.broadcast_to(d, (u.shape[0],)) for d in deltas]) if deltas else np.zeros((u.shape[0], 0))
        return X, D

    def boxes(self, lo: np.ndarray, hi: np.ndarray, signs: np.ndarray, centred: bool = False) -> list[Box]:
        """Enclosures of every signed step's discriminant (and its derivative in the one input)
        over input intervals `[lo, hi]` `(P,)`, for each sign vector of `signs` `(S, m)`: Boxes of
        shape `(S, P)`; with `centred`, every step's tightened by its mean-value form about each
        interval's middle (`evaluate`: about twice the work, far narrower down a chain of dyads)."""
        lo, hi = np.broadcast_to(lo, (np.size(lo),)), np.broadcast_to(hi, (np.size(hi),))
        wide = hi > lo
        if not centred:
            return self._boxes(lo, hi, signs, False)
        if wide.all() or not wide.any():
            return self._boxes(lo, hi, signs, bool(wide.any()))
        w, n = self._boxes(lo[wide], hi[wide], signs, True), self._boxes(lo[~wide], hi[~wide], signs, False)
        out = []
        for a, b in zip(w, n, strict=True):  # back in the given order: the thin ones need no centring
            v = np.empty(a.v.shape[:-1] + (lo.size,))
            d = np.empty(a.d.shape[:-1] + (lo.size,))
            v[..., wide], v[..., ~wide] = a.v, b.v
            d[..., wide], d[..., ~wide] = a.d, b.d
            out.append(Box(v, d))
        return out

    def _boxes(self, lo: np.ndarray, hi: np.ndarray, signs: np.ndarray, centred: bool) -> list[Box]:
        u = Box.variable(lo[None], hi[None])
        if not centred:
            return self.boxes_of([u], signs)
        mid = 0.5 * (lo + hi)[None]
        return self.boxes_of([u], signs, ([Box.of(mid, mid, 1.0, 1.0)], half_width(lo[None], hi[None], mid)))

    def boxes_of(self, inputs: Sequence[Box], signs: np.ndarray,
                 centre: tuple[Sequence[Box], np.ndarray] | None = None) -> list[Box]:
        """Enclosures of every signed step's discriminant for input enclosures `inputs` (one Box
        per input, shape `(1, P)`; their derivatives in whatever one parameter they share) and each
        sign vector of `signs` `(S, m)`: Boxes of shape `(S, P)`. `centre`: the inputs at the
        parameter's middle and its half-width (`evaluate`)."""
        cols = [signs[:, i:i + 1] for i in range(signs.shape[1])]
        _, deltas = self.evaluate(list(inputs), cols, BOXES, centre=centre)
        return deltas


def half_width(lo: np.ndarray, hi: np.ndarray, mid: np.ndarray) -> np.ndarray:
    """A bound, rounded up, on `|t - mid|` for `t` in `[lo, hi]`."""
    return np.nextafter(np.maximum(mid - lo, hi - mid), np.inf)


def _centred(value: Any, mid: Any, r: np.ndarray) -> Any:
    """`value` (a Box over the parameter's interval) intersected with its mean-value form about the
    interval's middle: `mid`'s enclosure plus `value`'s derivative enclosure times `[-r, r]`,
    rounded outward. Constants pass through."""
    if not isinstance(value, Box) or not isinstance(mid, Box):
        return value
    lo, hi = mul_bounds(value.d[0], value.d[1], -r, r)
    with np.errstate(invalid="ignore"):
        mlo = np.nextafter(mid.v[0] + lo, -np.inf)
        mhi = np.nextafter(mid.v[1] + hi, np.inf)
    v = np.stack(np.broadcast_arrays(np.fmax(value.v[0], mlo), np.fmin(value.v[1], mhi)))
    return Box(v, np.broadcast_to(value.d, v.shape) if value.d.shape != v.shape else value.d)


class Ops:
    """The operations `Construction.evaluate` needs beyond + - *: for floats or Boxes."""

    def __init__(self, zero: Any, sqrt0: Callable, sqr: Callable, inv: Callable, cos: Callable, sin: Callable) -> None:
        self.zero, self.sqrt0, self.sqr, self.inv, self.cos, self.sin = zero, sqrt0, sqr, inv, cos, sin


def _float_inv(x):
    with np.errstate(divide="ignore"):
        return 1.0 / x


def _box_sqrt0(x):
    return sqrt0(x) if isinstance(x, Box) else float(np.sqrt(max(x, 0.0)))


FLOAT = Ops(0.0, lambda x: np.sqrt(np.maximum(x, 0.0)), lambda x: x * x, _float_inv, np.cos, np.sin)
BOXES = Ops(0.0, _box_sqrt0, lambda x: x.sqr() if isinstance(x, Box) else x * x,
            lambda x: reciprocal(x) if isinstance(x, Box) else 1.0 / x, cos, sin)
