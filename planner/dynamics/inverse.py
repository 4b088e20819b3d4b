"""The dynamics of a motion of the closed chain: mass properties and loads (`Inertia`, validated
once), and the inverse dynamics along a timed motion (`inverse_dynamics`): the torques of the
actuated joints, their power and the reaction force at every pivot.

Model (`../shared/design/api.md`, "Dynamics"): link `i` has mass `m_i`, its centre of mass at
`p_i + l_i (along_i u_i + normal_i w_i)` (`u_i` its direction, `w_i = R90 u_i`, the fractions of
coupler points) and moment of inertia `I_i` about it; gravity `g` in the mechanism's frame;
constant point forces at coupler points and constant torques on links. The base (link 0) is
fixed and takes every reaction. A motor at joint `j` (between links `j-1` and `j`) applies `+tau_j`
to link `j` and `-tau_j` to link `j-1`.

Method (the principle of virtual power, in the non-base link angles `q = theta_1..theta_{n-1}`):
with `r(q, qd, qdd)` the generalised inertia, gravity and load forces, computed link by link with
prefix and suffix sums (O(n) per sample, vectorised over samples), the motion needs

    r = B_a^T tau + J^T lambda

where `B_a` maps `qd` to the actuated joints' rates and `J = d(p_n)/dq` is the closure's Jacobian
(`lambda` the force the base applies to link `n-1` at joint 0). The rows are bidiagonal in the
joint torques: with `T_j` the torque at joint `j` (0 without a motor), `T_j = T_1 - R_j + R90(p_j -
p_1) . lambda` with `R_j` the sum of the rows before `j`, so everything is affine in the three
numbers `(T_1, lambda)` (`R90` turns by 90 degrees). With exactly `n - 3` actuated joints the three joints without a motor
(`T = 0` there) fix them: a 3 x 3 system per sample, singular exactly where those three pivots
are collinear. With more, the torques are the least-norm solution (a small KKT system); with
fewer, a `DynamicsError`. Then the pin forces follow link by link from each link's Newton
equation. O(n) per sample either way. `tests/truth.py` solves every link's free-body equations (forces and
moments) with the pin forces as one linear system instead.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from planner.errors import PlannerError
from planner.loop.linkage import Linkage

__all__ = ["Dynamics", "DynamicsError", "Inertia", "actuated_joints", "inverse_dynamics", "motor_summary"]

#: A sample is singular (the actuated joints cannot drive the chain there, and no torques are
#: given for it) when the three passive pivots' triangle has a quality (4 sqrt(3) area over the sum
#: of its squared sides, 1 when equilateral) below 1 / this; with more motors, when the least-norm
#: system's condition number passes this squared.
SINGULAR_CONDITION = 1e8


class DynamicsError(PlannerError):
    """Mass properties, loads or actuated joints are malformed, or too few joints are actuated."""

    default_field = "mechanism.inertia"


def _finite(value: object, name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise DynamicsError(f"`{name}` must be numbers, got {value!r}", name) from None
    if shape is not None and arr.shape != shape:
        raise DynamicsError(f"`{name}` must have shape {shape}, got {arr.shape}", name)
    if not np.isfinite(arr).all():
        raise DynamicsError(f"`{name}` must be finite, got {value!r}", name)
    return arr


@dataclass(frozen=True)
class PointForce:
    """A constant force `force (2,)` at the point `along, normal` (fractions) of link `link`."""

    link: int
    along: float
    normal: float
    force: np.ndarray


@dataclass(frozen=True)
class Inertia:
    """Validated mass properties and loads of an `n`-link chain.

    mass: `(n,)` (>= 0; link 0's is ignored: the base is fixed).
    com: `(n, 2)` each link's centre of mass as fractions `along, normal` of the link.
    inertia: `(n,)` moments of inertia about the centres of mass (>= 0).
    gravity: `(2,)` in the mechanism's frame.
    forces: constant point forces; torques: `(n,)` constant torque on each link.
    """

    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    gravity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    forces: tuple[PointForce, ...] = ()
    torques: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.mass.size)

    @classmethod
    def of(cls, links: Sequence[Mapping], gravity: object = None, loads: Sequence[Mapping] = (),
           points: Mapping[str, tuple[int, float, float]] | None = None) -> Inertia:
        """From a request's `inertia` (per link `{"mass", "com": [along, normal], "inertia"}`, the
        base's entry, `links[0]`, ignored and allowed to be None),
        `gravity` `[gx, gy]` and `loads` (`{"point": name, "force": [fx, fy]}` at a coupler point
        of `points` (name -> link, along, normal), or `{"link": i, "torque": t}`); a
        `DynamicsError` naming the field for anything malformed."""
        n = len(links)
        mass, com, inertia = np.zeros(n), np.zeros((n, 2)), np.zeros(n)
        for i, link in enumerate(links):
            where = f"mechanism.inertia[{i}]"
            if i == 0 and link is None:  # the base never moves: its entry is ignored, so it may be null
                continue
            if not isinstance(link, Mapping) or not {"mass", "com", "inertia"} <= set(link) or len(link) != 3:
                raise DynamicsError(f"`{where}` must be {{\"mass\", \"com\": [along, normal], \"inertia\"}}", where)
            mass[i] = _finite(link["mass"], f"{where}.mass", ())
            com[i] = _finite(link["com"], f"{where}.com", (2,))
            inertia[i] = _finite(link["inertia"], f"{where}.inertia", ())
            for key, value in (("mass", mass[i]), ("inertia", inertia[i])):
                if value < 0:
                    raise DynamicsError(f"`{where}.{key}` is {value:g}: it must be >= 0", f"{where}.{key}")
        g = np.zeros(2) if gravity is None else _finite(gravity, "mechanism.gravity", (2,))
        forces, torques = [], np.zeros(n)
        for k, load in enumerate(loads):
            where = f"mechanism.loads[{k}]"
            if isinstance(load, Mapping) and set(load) == {"point", "force"}:
                name = load["point"]
                if points is None or name not in points:
                    known = ", ".join(sorted(points or {})) or "none"
                    raise DynamicsError(f"`{where}.point` is {name!r}, not a coupler point (known: {known})", f"{where}.point")
                on, along, normal = points[name]
                forces.append(PointForce(int(on), float(along), float(normal), _finite(load["force"], f"{where}.force", (2,))))
            elif isinstance(load, Mapping) and set(load) == {"link", "torque"}:
                on = load["link"]
                if isinstance(on, bool) or not isinstance(on, (int, np.integer)) or not 1 <= int(on) < n:
                    raise DynamicsError(f"`{where}.link` must be a moving link, 1 to {n - 1}, got {on!r}", f"{where}.link")
                torques[int(on)] += float(_finite(load["torque"], f"{where}.torque", ()))
            else:
                raise DynamicsError(f"`{where}` must be {{\"point\", \"force\": [fx, fy]}} or {{\"link\", \"torque\"}}", where)
        return cls(mass, com, inertia, g, tuple(forces), torques)


@dataclass(frozen=True)
class Dynamics:
    """The inverse dynamics of a timed motion of `K` samples with `a` actuated joints.

    actuated: `(a,)` the actuated joints.
    torques: `(K, a)` their torques (NaN at singular samples).
    power: `(K, a)` each motor's power, torque times joint rate.
    reactions: `(K, n, 2)` the force at each pivot `j`, exerted by link `j-1` on link `j` (pivot 0:
        by link `n-1` on the base).
    singular: `(K,)` samples where the actuated joints cannot drive the chain.
    least_norm: whether more than `n - 3` joints are actuated (the least-norm torques).
    """

    actuated: np.ndarray
    torques: np.ndarray
    power: np.ndarray
    reactions: np.ndarray
    singular: np.ndarray
    least_norm: bool

    def summary(self, times: np.ndarray | None = None) -> list[dict]:
        """Per motor: `peak_torque` (largest magnitude), `rms_torque` (over time when `times (K,)`
        are given, else over samples) and `peak_power`, over the regular samples."""
        return [dict(m, joint=int(joint)) for m, joint in
                zip(motor_summary(self.torques, self.power, self.singular, times), self.actuated.tolist(), strict=True)]


def motor_summary(torques: np.ndarray, power: np.ndarray, singular: np.ndarray, times: np.ndarray | None = None
                  ) -> list[dict]:
    """Per column of `torques` and `power` `(K, a)`: `peak_torque`, `rms_torque` (over time when
    `times (K,)` are given, else over samples) and `peak_power`, over the samples not `singular` `(K,)`."""
    ok = ~np.asarray(singular, dtype=bool)
    out = []
    for c in range(torques.shape[1]):
        tau, pw = torques[ok, c], power[ok, c]
        if times is not None and ok.sum() > 1:
            t = np.asarray(times, dtype=float)[ok]
            span = float(t[-1] - t[0])
            rms = math.sqrt(float(np.trapezoid(tau * tau, t)) / span) if span > 0 else float(np.sqrt(np.mean(tau * tau)))
        else:
            rms = float(np.sqrt(np.mean(tau * tau))) if tau.size else float("nan")
        out.append({"peak_torque": float(np.abs(tau).max(initial=0.0)), "rms_torque": rms,
                    "peak_power": float(np.abs(pw).max(initial=0.0))})
    return out


def actuated_joints(actuated: object, n: int, field: str = "actuated") -> np.ndarray:
    """The actuated joints `(a,)` of an `n`-link chain, checked: distinct joints, at least `n - 3`
    (a `DynamicsError` at `field` otherwise)."""
    arr = np.asarray(actuated)
    if arr.ndim != 1:
        raise DynamicsError(f"`{field}` must be a list of joints, got {actuated!r}", field)
    if arr.size < n - 3:
        raise DynamicsError(f"{arr.size} actuated joints cannot drive a chain of {n} links: its motion has n - 3 = {n - 3} "
                            "degrees of freedom, so at least that many joints need motors", field)
    if arr.dtype.kind not in "iu" or len(set(arr.tolist())) != arr.size or arr.min() < 0 or arr.max() >= n:
        raise DynamicsError(f"`{field}` must be distinct joints 0 to {n - 1}, got {actuated!r}", field)
    return arr.astype(int)


def _joint_map(n: int, actuated: np.ndarray) -> np.ndarray:
    """`(a, n-1)`: each actuated joint's rate in terms of the non-base link rates (joint j is
    `theta_j - theta_{j-1}`; the base's rate is 0)."""
    B = np.zeros((actuated.size, n - 1))
    for c, j in enumerate(actuated.tolist()):
        if j >= 1:
            B[c, j - 1] += 1.0
        if j - 1 >= 1:
            B[c, j - 2] -= 1.0
        if j == 0:
            B[c, n - 2] -= 1.0
    return B


def inverse_dynamics(linkage: Linkage, inertia: Inertia, path: object, rates: object, accelerations: object,
                     actuated: object) -> Dynamics:
    """Torques of the `actuated` joints and pivot forces along a motion of link angles `path (K,
    n)` with link-angle rates `rates (K, n)` and accelerations `accelerations (K, n)` (the base's
    are 0), in the units of the lengths, masses and time given; see the module's docstring."""
    L = linkage.lengths
    n = linkage.n
    if inertia.n != n:
        raise DynamicsError(f"`mechanism.inertia` has {inertia.n} links, the chain {n}", "mechanism.inertia")
    act = actuated_joints(actuated, n)
    th = np.atleast_2d(np.asarray(path, dtype=float))
    qd = np.atleast_2d(np.asarray(rates, dtype=float))
    qdd = np.atleast_2d(np.asarray(accelerations, dtype=float))
    for name, arr in (("rates", qd), ("accelerations", qdd)):
        if arr.shape != th.shape:
            raise DynamicsError(f"`{name}` must have the path's shape {th.shape}, got {arr.shape}", name)
    K = th.shape[0]
    u = np.stack([np.cos(th), np.sin(th)], axis=-1)  # (K, n, 2)
    w = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    # each joint's acceleration is the sum of the links' before it: l_j (w_j qdd_j - u_j qd_j^2)
    la = L[None, :, None] * (w * qdd[..., None] - u * (qd * qd)[..., None])
    joint_acc = np.concatenate([np.zeros((K, 1, 2)), np.cumsum(la, axis=1)], axis=1)  # (K, n+1, 2)
    along, normal = inertia.com[:, 0], inertia.com[:, 1]
    com_acc = joint_acc[:, :-1] + L[None, :, None] * (
        (along[None, :, None] * w - normal[None, :, None] * u) * qdd[..., None]
        - (along[None, :, None] * u + normal[None, :, None] * w) * (qd * qd)[..., None])
    m = inertia.mass.copy()
    m[0] = 0.0  # the base does not move
    f = m[None, :, None] * (com_acc - inertia.gravity)  # (K, n, 2): each link's net force less gravity
    # the generalised force of theta_j: f_i . dc_i/dtheta_j summed over links i (dc_i/dtheta_j =
    # l_j w_j for j < i, the link's own lever arm for j = i), plus I_j qdd_j, less the loads'
    after = np.cumsum(f[:, ::-1], axis=1)[:, ::-1]  # sum over i >= j
    beyond = np.concatenate([after[:, 1:], np.zeros((K, 1, 2))], axis=1)  # sum over i > j
    own = L[None, :, None] * (along[None, :, None] * w - normal[None, :, None] * u)
    r = L[None, :] * np.einsum("kjx,kjx->kj", w, beyond) + np.einsum("kjx,kjx->kj", own, f) + inertia.inertia * qdd
    ext = np.zeros((K, n, 2))  # the loads' forces on each link (for the pin forces)
    if inertia.torques is not None:
        r -= inertia.torques[None, :]
    for pf in inertia.forces:
        k = pf.link
        arm = L[k] * (pf.along * w[:, k] - pf.normal * u[:, k])
        r[:, k] -= arm @ pf.force
        r[:, 1:k] -= L[None, 1:k] * np.einsum("kjx,x->kj", w[:, 1:k], pf.force)
        ext[:, k] += pf.force
    r = r[:, 1:]  # the base's angle is fixed: q = theta_1 .. theta_{n-1}
    # with T_j the torque at joint j (0 where there is no motor; T_n is joint 0's), the rows read
    # r_j = T_j - T_{j+1} + l_j w_j . lambda, so T_j = T_1 - R_j + R90(p_j - p_1) . lambda: affine
    # in z = (T_1, lambda), with R_j the sum of r_i over i < j
    R = np.concatenate([np.zeros((K, 1)), np.cumsum(r, axis=1)], axis=1)  # (K, n): joints 1 .. n
    rel = np.cumsum(L[None, :, None] * u, axis=1)  # p_1 .. p_n
    rel -= rel[:, :1]
    S = np.stack([-rel[..., 1], rel[..., 0]], axis=-1) / linkage.total  # scaled: z[1:] is lambda * total
    D = np.concatenate([np.ones((K, n, 1)), S], axis=2)  # (K, n, 3): T = -R + D z
    at = np.where(act == 0, n, act) - 1  # each actuated joint's row of R and D (joint 0 is the last)
    free = np.setdiff1d(np.arange(n), at)  # the joints without a motor: T = 0 there
    Du, Ru = D[:, free], R[:, free]
    if act.size == n - 3:  # three joints without a motor: T_u = 0 fixes z
        # singular where their three pivots are collinear: the triangle's quality 4 sqrt(3) area /
        # (sum of its squared sides), 1 for an equilateral one, against 1 / SINGULAR_CONDITION
        e1, e2 = S[:, free[1]] - S[:, free[0]], S[:, free[2]] - S[:, free[0]]
        area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
        sides = (e1 * e1).sum(axis=1) + (e2 * e2).sum(axis=1) + ((e2 - e1) ** 2).sum(axis=1)
        singular = ~(4.0 * np.sqrt(3.0) * area > sides / SINGULAR_CONDITION)
        z = np.full((K, 3), np.nan)
        good = np.flatnonzero(~singular)
        if good.size:
            z[good] = np.linalg.solve(Du[good], Ru[good, :, None])[..., 0]
    else:  # least-norm: min |T_a|^2 subject to T_u = 0, a small KKT system per sample
        Da, Ra = D[:, at], R[:, at]
        m_u = free.size
        kkt = np.zeros((K, 3 + m_u, 3 + m_u))
        kkt[:, :3, :3] = Da.transpose(0, 2, 1) @ Da
        kkt[:, :3, 3:] = Du.transpose(0, 2, 1)
        kkt[:, 3:, :3] = Du
        rhs = np.concatenate([(Da.transpose(0, 2, 1) @ Ra[..., None])[..., 0], Ru], axis=1)
        cond = np.linalg.cond(kkt)
        singular = ~(cond < SINGULAR_CONDITION ** 2)
        z = np.full((K, 3), np.nan)
        good = np.flatnonzero(~singular)
        if good.size:
            z[good] = np.linalg.solve(kkt[good], rhs[good, :, None])[:, :3, 0]
    tau = np.einsum("kjc,kc->kj", D[:, at], z) - R[:, at]
    lam = z[:, 1:] / linkage.total
    # pin forces: F_{i+1} (link i on link i+1) = F_i + m_i g + loads_i - m_i a_i, from F_n = -lambda
    net = m[None, :, None] * (inertia.gravity - com_acc) + ext  # (K, n, 2)
    reactions = np.zeros((K, n, 2))
    force = -lam  # pivot 0: link n-1 on the base
    reactions[:, 0] = force
    for i in range(n - 1, 0, -1):  # F_i = F_{i+1} - net_i
        force = force - net[:, i]
        reactions[:, i] = force
    rates_a = qd[:, 1:] @ _joint_map(n, act).T
    return Dynamics(act, tau, tau * rates_a, reactions, singular, act.size > n - 3)
