"""The dynamics of a linkage's motion (linkages.md section 5, api.md "Linkages" and "Dynamics"):
mass properties and loads by link and joint name (`LinkageInertia`, validated once), the inputs'
torques or forces by virtual power, and every pin's reaction from each body's Newton-Euler
equations.

Model. A link has a mass, its centre of mass at `along, normal` fractions of the vector between
its angle's two points (its first two fixed joints, as for coupler points) and a moment of
inertia about it; a joint may carry a point mass, which rides on the first link the joint is
fixed on (a ground pin's is ignored). Gravity `g`; constant loads: a force at a joint or a coupler
point, a torque on a link, a force between two joints (positive apart: a spring, a passive
cylinder). A crank input applies `+tau` to its link and `-tau` to the link it is measured against;
an actuator pushes its two pins apart with `F`; a slider input pushes its pin along the slot with
`F` (the guide takes `-F`). Slots are frictionless; pins massless.

Inputs by virtual power, in the inputs' own partial rates (`planner.linkages.rates`): with every
point's velocity `v = sum_i X_{u_i} du_i/dt`, the power balance of each input's partial motion
gives `tau_i = sum m (a - g) . c_{u_i} + I alpha theta_{u_i} - (the loads' share)`. Along a
path in its length `s`, accelerations are `a = X_s sdd + X_ss sd^2`, so `tau_i` is affine in `sdd`
and `sd^2`: the coefficients TOPP-RA's torque constraint takes (`torque_coefficients`).

Reactions by Newton-Euler: per moving link three equations (forces, moment about its centre of
mass); every pin that is not on the ground is massless and in equilibrium (the links' pulls, a
slot's normal force, an actuator's or a load's force), which gives the force on its first link
from the rest; the unknowns are the force on each other link at each of its pins, each slider's
normal force and the inputs: square when the mobility equals the inputs, one dense solve per
sample, singular exactly where a dyad is in line (the inputs cannot drive the mechanism there):
such samples are reported, with no values.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.dynamics import DynamicsError
from planner.linalg import solve_many

from .construct import Construction
from .model import GROUND
from .rates import coordinate_rates, point_rates

__all__ = ["LinkageDynamics", "LinkageInertia", "inverse_dynamics", "newton_euler", "reaction_pins", "singular_samples",
           "torque_coefficients"]

#: A sample is singular (the inputs cannot drive the mechanism) where a dyad's orientation, the
#: sine of the angle between its links, is below this.
SINGULAR_SINE = 1e-6


def _numbers(value: object, where: str, shape: tuple[int, ...] = ()) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DynamicsError(f"`{where}` must be numbers, got {value!r}", where) from None
    if arr.shape != shape or not np.isfinite(arr).all():
        raise DynamicsError(f"`{where}` must be {'a finite number' if not shape else f'{shape[0]} finite numbers'}, "
                            f"got {value!r}", where)
    return arr


@dataclass(frozen=True)
class LinkageInertia:
    """Validated mass properties and loads of a linkage with `B` links and `P` points.

    mass, inertia: `(B,)` per link (>= 0); com: `(B, 2)` fractions `along, normal`.
    point_mass: `(P,)` a point mass at each joint (0 elsewhere and on ground pins).
    gravity: `(2,)`.
    forces: `(f,)` of `(point index or None, link index or -1, along, normal, force (2,))`: a force
        at a joint (the point index) or at a coupler point of a link.
    torques: `(B,)` on each link; between: `(p, q, force)` pushing joints `p` and `q` apart.
    """

    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    point_mass: np.ndarray
    gravity: np.ndarray
    forces: tuple[tuple[int | None, int, float, float, np.ndarray], ...] = ()
    torques: np.ndarray = field(default_factory=lambda: np.zeros(0))
    between: tuple[tuple[int, int, float], ...] = ()

    @classmethod
    def of(cls, construction: Construction, inertia: Mapping[str, Any], gravity: object = None,
           loads: Sequence[Mapping[str, Any]] = ()) -> LinkageInertia:
        """From a request's `inertia` (a link's name -> `{"mass", "com": [along, normal],
        "inertia"}`, a joint's name -> `{"mass"}`), `gravity` `[gx, gy]` and `loads`
        (`{"point": joint or coupler point, "force": [fx, fy]}`, `{"link": name, "torque": t}`,
        `{"between": [joint, joint], "force": f}`); a `DynamicsError` naming the field otherwise."""
        L = construction.linkage
        links = {lk.name: b for b, lk in enumerate(L.links)}
        joints = {j.name: k for k, j in enumerate(L.joints)}
        B = len(L.links)
        mass, com, moment = np.zeros(B), np.zeros((B, 2)), np.zeros(B)
        point_mass = np.zeros(len(construction.points))
        for name, entry in (inertia or {}).items():
            where = f"mechanism.inertia.{name}"
            if name in links:
                if not isinstance(entry, Mapping) or set(entry) != {"mass", "com", "inertia"}:
                    raise DynamicsError(f"`{where}` must be {{\"mass\", \"com\": [along, normal], \"inertia\"}} for a link",
                                        where)
                b = links[name]
                mass[b] = _numbers(entry["mass"], f"{where}.mass")
                com[b] = _numbers(entry["com"], f"{where}.com", (2,))
                moment[b] = _numbers(entry["inertia"], f"{where}.inertia")
                for key, value in (("mass", mass[b]), ("inertia", moment[b])):
                    if value < 0:
                        raise DynamicsError(f"`{where}.{key}` is {value:g}: it must be >= 0", f"{where}.{key}")
            elif name in joints:
                if not isinstance(entry, Mapping) or set(entry) != {"mass"}:
                    raise DynamicsError(f"`{where}` must be {{\"mass\"}} for a joint (a point mass there)", where)
                m = float(_numbers(entry["mass"], f"{where}.mass"))
                if m < 0:
                    raise DynamicsError(f"`{where}.mass` is {m:g}: it must be >= 0", f"{where}.mass")
                if not L.joints[joints[name]].ground:
                    point_mass[joints[name]] = m
            else:
                raise DynamicsError(f"`mechanism.inertia` names {name!r}, which is neither a link nor a joint of this "
                                    f"linkage (links: {', '.join(links)})", "mechanism.inertia")
        g = np.zeros(2) if gravity is None else _numbers(gravity, "mechanism.gravity", (2,))
        couplers = {cp.name: cp for cp in L.coupler_points}
        forces: list[tuple[int | None, int, float, float, np.ndarray]] = []
        torques = np.zeros(B)
        between: list[tuple[int, int, float]] = []
        for k, load in enumerate(loads):
            where = f"mechanism.loads[{k}]"
            keys = set(load) if isinstance(load, Mapping) else set()
            if keys == {"point", "force"}:
                name = load["point"]
                force = _numbers(load["force"], f"{where}.force", (2,))
                if name in joints:
                    forces.append((joints[name], -1, 0.0, 0.0, force))
                elif name in couplers:
                    cp = couplers[name]
                    forces.append((None, links[cp.link], cp.along, cp.normal, force))
                else:
                    raise DynamicsError(f"`{where}.point` is {name!r}, neither a joint nor a coupler point", f"{where}.point")
            elif keys == {"link", "torque"}:
                if load["link"] not in links:
                    raise DynamicsError(f"`{where}.link` is {load['link']!r}, not a link of this linkage", f"{where}.link")
                torques[links[load["link"]]] += float(_numbers(load["torque"], f"{where}.torque"))
            elif keys == {"between", "force"}:
                pair = load["between"]
                if not isinstance(pair, Sequence) or len(pair) != 2 or any(p not in joints for p in pair) or pair[0] == pair[1]:
                    raise DynamicsError(f"`{where}.between` must name two joints, got {pair!r}", f"{where}.between")
                between.append((joints[pair[0]], joints[pair[1]], float(_numbers(load["force"], f"{where}.force"))))
            else:
                raise DynamicsError(f"`{where}` must be {{\"point\", \"force\": [fx, fy]}}, {{\"link\", \"torque\"}} or "
                                    "{\"between\": [joint, joint], \"force\"}", where)
        return cls(mass, com, moment, point_mass, g, tuple(forces), torques, tuple(between))


@dataclass(frozen=True)
class LinkageDynamics:
    """The inverse dynamics of a timed linkage motion of `K` samples.

    inputs: `(a,)` the inputs' names; forces: `(K, a)` each input's torque (a crank) or force
        (an actuator, a slider input), NaN where singular; power: `(K, a)` force times rate.
    pins: `(R,)` of `(joint, link)`: reactions `(K, R, 2)` is the force on that link at that joint
        (from the pin, the slot and the ground together; for a slider in a link's slot, listed
        after the fixed joints with its guide link, the slot's force on the guide), NaN where
        singular.
    singular: `(K,)` samples where the inputs cannot drive the mechanism (a dyad in line).
    """

    inputs: tuple[str, ...]
    forces: np.ndarray
    power: np.ndarray
    pins: tuple[tuple[str, str], ...]
    reactions: np.ndarray
    singular: np.ndarray


def _frame_points(construction: Construction) -> np.ndarray:
    """Per link, the two points of its angle `(B, 2)`."""
    return np.array([construction.angle_points(lk.name) for lk in construction.linkage.links])


def _perp(v: np.ndarray) -> np.ndarray:
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _coms(construction: Construction, inertia: LinkageInertia, X: np.ndarray) -> np.ndarray:
    """Each link's centre of mass `(K, B, 2)` (linear in the points, so also of their rates)."""
    fp = _frame_points(construction)
    a, b = X[:, fp[:, 0]], X[:, fp[:, 1]]
    v = b - a
    return a + inertia.com[:, 0, None] * v + inertia.com[:, 1, None] * _perp(v)


def _load_points(construction: Construction, inertia: LinkageInertia, X: np.ndarray) -> np.ndarray:
    """Each point force's point of application `(K, f, 2)` (linear in the points)."""
    fp = _frame_points(construction)
    out = np.empty((X.shape[0], len(inertia.forces), 2))
    for k, (point, link, along, normal, _) in enumerate(inertia.forces):
        if point is not None:
            out[:, k] = X[:, point]
        else:
            a, b = X[:, fp[link, 0]], X[:, fp[link, 1]]
            v = b - a
            out[:, k] = a + along * v + normal * _perp(v)
    return out


def _input_partials(construction: Construction, U: np.ndarray, signs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every point's and every link angle's partial rate in each input, `(a, K, P, 2)` and `(a, K, B)`."""
    a = U.shape[1]
    B = len(construction.linkage.links)
    dX, dth = [], []
    for i in range(a):
        e = np.zeros_like(U)
        e[:, i] = 1.0
        X, d1, d2 = point_rates(construction, U, e, signs)
        dQ, _ = coordinate_rates(construction, e, X, d1, d2)
        dX.append(d1)
        dth.append(dQ[:, a:a + B])
    return np.stack(dX), np.stack(dth)


def _generalised(construction: Construction, inertia: LinkageInertia, X: np.ndarray, dXu: np.ndarray,
                 dthu: np.ndarray, acc: np.ndarray, alpha: np.ndarray, loads: bool = True) -> np.ndarray:
    """`(K, a)`: `sum m (acc - g) . c_u + I alpha theta_u` over the links and point masses, less the
    loads' share when `loads`, for the points' accelerations `acc` `(K, P, 2)` and the links'
    angular accelerations `alpha` `(K, B)` (pass zeros for the static part)."""
    c_acc = _coms(construction, inertia, acc)
    out = np.empty((X.shape[0], dXu.shape[0]))
    g = inertia.gravity if loads else np.zeros(2)
    for i in range(dXu.shape[0]):
        cu = _coms(construction, inertia, dXu[i])
        total = np.einsum("kb,kbd,kbd->k", np.broadcast_to(inertia.mass, cu.shape[:2]), c_acc - g, cu)
        total += (inertia.inertia * alpha * dthu[i]).sum(axis=1)
        total += np.einsum("p,kpd,kpd->k", inertia.point_mass, acc - g, dXu[i])
        if loads:
            if inertia.forces:
                pu = _load_points(construction, inertia, dXu[i])
                f = np.array([force for *_, force in inertia.forces])
                total -= np.einsum("fd,kfd->k", f, pu)
            total -= (inertia.torques * dthu[i]).sum(axis=1)
            for p, q, force in inertia.between:
                e = X[:, p] - X[:, q]
                e = e / np.hypot(e[:, 0], e[:, 1])[:, None]
                total -= force * np.einsum("kd,kd->k", e, dXu[i][:, p] - dXu[i][:, q])
        out[:, i] = total
    return out


def singular_samples(construction: Construction, X: np.ndarray) -> np.ndarray:
    """`(K,)` where a dyad is in line (to `SINGULAR_SINE`): the inputs cannot drive the mechanism."""
    if not construction.signed:
        return np.zeros(X.shape[0], dtype=bool)
    return (np.abs(construction.orientations(X)) < SINGULAR_SINE).any(axis=1)


def torque_coefficients(construction: Construction, inertia: LinkageInertia, U: np.ndarray, signs: np.ndarray,
                        X: np.ndarray, dX: np.ndarray, ddX: np.ndarray, dth: np.ndarray, ddth: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The inputs' forces as `a sdd + b sd^2 + c`, each `(K, a)`, along a path in its length `s`
    with inputs `U` `(K, a)`, signs `(K, m)`, points `X` and their first and second derivatives in
    `s` `(K, P, 2)`, the links' angles' `dth`, `ddth` `(K, B)`. NaN rows where singular."""
    dXu, dthu = _input_partials(construction, U, signs)
    zero_p, zero_b = np.zeros_like(X), np.zeros(dth.shape)
    c = _generalised(construction, inertia, X, dXu, dthu, zero_p, zero_b)
    a = _generalised(construction, inertia, X, dXu, dthu, dX, dth, loads=False)
    b = _generalised(construction, inertia, X, dXu, dthu, ddX, ddth, loads=False)
    bad = singular_samples(construction, X) | ~np.isfinite(a).all(axis=1) | ~np.isfinite(b).all(axis=1) \
        | ~np.isfinite(c).all(axis=1)
    for arr in (a, b, c):
        arr[bad] = np.nan
    return a, b, c


def _pins(construction: Construction) -> list[tuple[int, int]]:
    """Every (joint, link) where a joint is fixed on a link, as indices."""
    L = construction.linkage
    links = {lk.name: b for b, lk in enumerate(L.links)}
    return [(k, links[name]) for k, j in enumerate(L.joints) for name in L.links_of(j.name)]


def reaction_pins(construction: Construction) -> tuple[tuple[str, str], ...]:
    """The `(joint, link)` of each reaction `newton_euler` gives: every joint fixed on a link, then
    every slider in a link's slot with that guide link (its slot's force on the guide)."""
    L = construction.linkage
    fixed = tuple((L.joints[k].name, L.links[b].name) for k, b in _pins(construction))
    return fixed + tuple((j.name, str(j.guide)) for j in L.joints if j.slider and j.guide != GROUND)


def inverse_dynamics(construction: Construction, inertia: LinkageInertia, U: np.ndarray, signs: np.ndarray,
                     X: np.ndarray, acc: np.ndarray, alpha: np.ndarray, rates: np.ndarray) -> LinkageDynamics:
    """The inputs' forces (virtual power) and every pin's reaction (Newton-Euler) along a motion:
    inputs `U` `(K, a)` with signs `(K, m)`, points `X` and their accelerations `acc` `(K, P, 2)`,
    the links' angular accelerations `alpha` `(K, B)`, the inputs' rates `rates` `(K, a)`."""
    L = construction.linkage
    K, a = U.shape
    singular = singular_samples(construction, X)
    dXu, dthu = _input_partials(construction, U, signs)
    forces = _generalised(construction, inertia, X, dXu, dthu, acc, alpha)
    forces[singular] = np.nan
    reactions, _ = newton_euler(construction, inertia, X, acc, alpha)
    return LinkageDynamics(tuple(i.name for i in L.inputs), forces, forces * rates, reaction_pins(construction), reactions,
                           singular)


def newton_euler(construction: Construction, inertia: LinkageInertia, X: np.ndarray, acc: np.ndarray,
                 alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every pin's reaction `(K, R, 2)` (in `reaction_pins` order) and the inputs' forces `(K, a)` from the
    square Newton-Euler system per sample (see the module's docstring); NaN where singular.

    Each pin that is not on the ground is in equilibrium, so the force on its first link is the
    others' with the opposite sign plus what acts on the pin itself (a slot's normal force, an
    actuator's or a slider input's force, a load): it is substituted, which leaves three rows per
    link and as many unknowns."""
    L = construction.linkage
    pins = _pins(construction)
    singular = singular_samples(construction, X)
    K = X.shape[0]
    B = len(L.links)
    links = {lk.name: b for b, lk in enumerate(L.links)}
    first: dict[int, int] = {}  # a free pin -> the link whose force at it is substituted
    for k, b in pins:
        if not L.joints[k].ground:
            first.setdefault(k, b)
    unknown = [r for r, (k, b) in enumerate(pins) if k not in first or first[k] != b]
    sliders = [k for k, j in enumerate(L.joints) if j.slider]
    n_rows, n_cols = 3 * B, 2 * len(unknown) + len(sliders) + len(L.inputs)
    if n_rows != n_cols:
        raise DynamicsError(f"the linkage's Newton-Euler system has {n_rows} equations for {n_cols} unknowns: its "
                            "inputs do not match its mobility", "mechanism.inputs")
    A = np.zeros((K, n_rows, n_cols))
    rhs = np.zeros((K, n_rows))
    c = _coms(construction, inertia, X)
    c_acc = _coms(construction, inertia, acc)
    g = inertia.gravity
    size = construction.longest
    on_pin: dict[int, list[tuple[int, np.ndarray | None, float]]] = {k: [] for k in first}  # (column, direction, sign)
    known = {k: np.zeros((K, 2)) for k in first}  # the loads on each free pin

    def on_link(b: int, col: int, at: np.ndarray, direction: np.ndarray | None, sign: float = 1.0) -> None:
        """Unknown `col` acts on link `b` at points `at` `(K, 2)`, times `sign`: along `direction`
        `(K, 2)` (one column) or as a free 2-vector (columns col, col + 1). Moments are in units of
        `size`."""
        r = at - c[:, b]
        if direction is None:
            A[:, 3 * b, col] += sign
            A[:, 3 * b + 1, col + 1] += sign
            A[:, 3 * b + 2, col] += -sign * r[:, 1] / size
            A[:, 3 * b + 2, col + 1] += sign * r[:, 0] / size
        else:
            A[:, 3 * b, col] += sign * direction[:, 0]
            A[:, 3 * b + 1, col] += sign * direction[:, 1]
            A[:, 3 * b + 2, col] += sign * _cross(r, direction) / size

    def through_pin(k: int, col: int, direction: np.ndarray | None, sign: float = 1.0) -> None:
        """Unknown `col` acts on free pin `k` (passed on to its first link); on a ground pin, the ground takes it."""
        if k in first:
            on_link(first[k], col, X[:, k], direction, sign)
            on_pin[k].append((col, direction, sign))

    def load_on_pin(k: int, force: np.ndarray) -> None:
        if k in first:
            b = first[k]
            rhs[:, 3 * b:3 * b + 2] -= force
            rhs[:, 3 * b + 2] -= _cross(X[:, k] - c[:, b], np.broadcast_to(force, (K, 2))) / size
            known[k] = known[k] + force

    # inertia and known loads on each link: sum F = m (a_c - g) - F_ext, sum M_c = I alpha - T - r x F_ext
    for b in range(B):
        rhs[:, 3 * b:3 * b + 2] = inertia.mass[b] * (c_acc[:, b] - g)
        rhs[:, 3 * b + 2] = (inertia.inertia[b] * alpha[:, b] - inertia.torques[b]) / size
    points = _load_points(construction, inertia, X)
    for k, (point, link, _, _, force) in enumerate(inertia.forces):
        if point is not None:
            load_on_pin(point, np.broadcast_to(force, (K, 2)))
            continue
        rhs[:, 3 * link:3 * link + 2] -= force
        rhs[:, 3 * link + 2] -= _cross(points[:, k] - c[:, link], np.broadcast_to(force, (K, 2))) / size
    for p in range(len(L.joints)):
        m = float(inertia.point_mass[p])
        if m:
            b = links[L.links_of(L.joints[p].name)[0]]
            f = m * (acc[:, p] - g)
            rhs[:, 3 * b:3 * b + 2] += f
            rhs[:, 3 * b + 2] += _cross(X[:, p] - c[:, b], f) / size
    for p, q, push in inertia.between:
        e = X[:, p] - X[:, q]
        e = e / np.hypot(e[:, 0], e[:, 1])[:, None]
        load_on_pin(p, push * e)
        load_on_pin(q, -push * e)
    # pin forces: +f on its link, and (a free pin's) -f on its first link in the substituted force
    for i, r in enumerate(unknown):
        k, b = pins[r]
        on_link(b, 2 * i, X[:, k], None)
        through_pin(k, 2 * i, None, -1.0)
    col = 2 * len(unknown)
    on_guide: dict[int, list[tuple[int, np.ndarray]]] = {}  # a slider in a link's slot -> (column, direction on the guide)
    for k in sliders:  # a slot's normal force lam n on the pin, -lam n on the guide
        j = L.joints[k]
        _, axis = L.slider_line(j.name, X)
        n = _perp(axis)
        through_pin(k, col, n)
        if j.guide in links:
            on_link(links[j.guide], col, X[:, k], -n)
            on_guide.setdefault(k, []).append((col, -n))
        col += 1
    for inp in L.inputs:
        if inp.kind == "crank":
            assert inp.link is not None
            A[:, 3 * links[inp.link] + 2, col] += 1.0 / size
            if inp.against in links:
                A[:, 3 * links[inp.against] + 2, col] -= 1.0 / size
        elif inp.kind == "actuator":
            p, q = (L.index(name) for name in inp.joints)
            e = X[:, p] - X[:, q]
            e = e / np.hypot(e[:, 0], e[:, 1])[:, None]
            through_pin(p, col, e)
            through_pin(q, col, -e)
        else:
            k = L.index(inp.joints[0])
            _, axis = L.slider_line(inp.joints[0], X)
            through_pin(k, col, axis)
            guide = L.joints[k].guide
            if guide in links:
                on_link(links[guide], col, X[:, k], -axis)
                on_guide[k].append((col, -axis))
        col += 1
    sol = np.full((K, n_cols), np.nan)
    ok = np.flatnonzero(~singular)
    sol[ok] = solve_many(A[ok], rhs[ok], overwrite_a=True)  # NaN where singular to rounding though no dyad is in line
    reactions = np.empty((K, len(pins) + len(on_guide), 2))
    for r, cols in enumerate(on_guide.values(), start=len(pins)):  # the slots' forces on their guides
        reactions[:, r] = sum(sol[:, col:col + 1] * direction for col, direction in cols)
    for i, r in enumerate(unknown):
        reactions[:, r] = sol[:, 2 * i:2 * i + 2]
    for r, (k, b) in enumerate(pins):  # the substituted forces, from the pins' equilibrium
        if k in first and first[k] == b:
            f = known[k].copy()
            for col, direction, sign in on_pin[k]:
                f += sign * (sol[:, col:col + 2] if direction is None else sol[:, col:col + 1] * direction)
            reactions[:, r] = f
    return reactions, sol[:, n_cols - len(L.inputs):]
