"""The reference transcription for smoothing a linkage's motion (linkages.md section 5): natural
coordinates, handed to Ipopt without nbar's structure. `_linkage_smooth` is what ships; this one
is what it is measured and checked against (`bench.linkage_motion`, the tests).

Variables at every interior knot: the inputs and every point the constructions place (joints and
the slot links' frame points). Rows at every interior knot: each step's own equations in
implicit form (a rigid point's place on its link, a crank's or a slider input's definition, a
dyad's two distances or a distance and a slot's line, a slotted link's length and offset), and
every dyad's orientation kept on its planned side by a margin. The objective is the reduced
transcription's: the squared second differences of the inputs and of every joint's position.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from planner.linkages.construct import Construction

from ._linkage_smooth import _resample

__all__ = ["natural_smooth"]


def _rows(construction: Construction, u, P, signs: tuple[int, ...], margin: float):
    """The equations (== 0) and orientations (>= margin) of one knot with inputs `u` and points `P`
    (a list of 2-vectors, ground points as constants)."""
    eq, ineq = [], []

    def perp(v):
        return ca.vertcat(-v[1], v[0])

    def cross(a, b):
        return a[0] * b[1] - a[1] * b[0]

    for s in construction.steps:
        k = s.kind
        if k == "ground":
            continue
        p = P[s.places[0]]
        if k == "rigid":
            a, b = P[s.uses[0]], P[s.uses[1]]
            lam, mu = s.consts
            eq.append(p - (a + lam * (b - a) + mu * perp(b - a)))
        elif k == "crank":
            o = P[s.uses[0]]
            r, scale = s.consts
            c, sn = ca.cos(u[s.input]), ca.sin(u[s.input])
            if len(s.uses) == 1:
                eq.append(p - (o + r * ca.vertcat(c, sn)))
            else:
                v = (P[s.uses[2]] - P[s.uses[1]]) * (r / scale)
                eq.append(p - (o + ca.vertcat(c * v[0] - sn * v[1], c * v[1] + sn * v[0])))
        elif k == "slider":
            q, e = _line(s.consts, s.uses, P)
            eq.append(p - (q + e * u[s.input]))
        elif k == "rrr":
            a, b = P[s.uses[0]], P[s.uses[1]]
            da = u[s.input] if s.input >= 0 else s.consts[0]
            eq.append(ca.vertcat(ca.sumsqr(p - a) - da * da, ca.sumsqr(p - b) - s.consts[1] ** 2))
            ineq.append(signs[s.sign] * cross(b - a, p - a) / (ca.norm_2(b - a) * ca.norm_2(p - a)) - margin)
        elif k == "rrp":
            a = P[s.uses[0]]
            q, e = _line(s.consts[1], s.uses[1:], P)
            eq.append(ca.vertcat(ca.sumsqr(p - a) - s.consts[0] ** 2, cross(e, p - q)))
            ineq.append(signs[s.sign] * ca.dot(p - a, e) / ca.norm_2(p - a) - margin)
        else:  # rpr: the frame point f of the slotted link, at `ell` from b, its slot at offset e through a
            b, a = P[s.uses[0]], P[s.uses[1]]
            e, ell = s.consts
            axis = (p - b) / ell
            eq.append(ca.vertcat(ca.sumsqr(p - b) - ell * ell, cross(axis, a - b) - e))
            ineq.append(signs[s.sign] * ca.dot(a - b, axis) / ca.norm_2(a - b) - margin)
    return ca.vertcat(*eq), (ca.vertcat(*ineq) if ineq else ca.SX(0, 1))


def _line(consts, uses, P):
    kind, q, e = consts
    if kind == "ground":
        return ca.DM(q), ca.DM(e)
    a, b = P[uses[0]], P[uses[1]]
    v = b - a
    pv = ca.vertcat(-v[1], v[0])
    return a + q[0] * v + q[1] * pv, e[0] * v + e[1] * pv


def natural_smooth(construction: Construction, U: np.ndarray, Q: np.ndarray, signs: np.ndarray, knots: int,
                   margin: float = 1e-3, max_cpu_s: float = 60.0) -> tuple[np.ndarray, str, int, float]:
    """The planned motion with inputs `U` `(K, a)`, coordinates `Q` `(K, c)` and sign vector `signs`
    `(m,)` smoothed over `knots` knots in natural coordinates: the knots' inputs `(knots, a)`,
    Ipopt's status, its iterations and the objective (comparable with `_linkage_smooth`'s)."""
    from planner.linkages.sampling import unit_scale

    a = U.shape[1]
    sg = tuple(int(x) for x in signs)
    x0_inputs = _resample(U, Q, unit_scale(construction), knots)
    X0, _ = construction.positions(x0_inputs, np.asarray(signs, dtype=float))
    npts = len(construction.points)
    ground = [s.places[0] for s in construction.steps if s.kind == "ground"]
    free = [k for k in range(npts) if k not in ground]
    moving_joints = [k for k, j in enumerate(construction.linkage.joints) if not j.ground]
    scale = np.array([1.0 if i.kind == "crank" else construction.longest for i in construction.linkage.inputs])
    per = a + 2 * len(free)
    W = ca.SX.sym("w", per, knots - 2)
    ends = [ca.DM(np.concatenate([x0_inputs[0], X0[0, free].ravel()])), ca.DM(np.concatenate([x0_inputs[-1], X0[-1, free].ravel()]))]
    cols = [ends[0]] + [W[:, j] for j in range(knots - 2)] + [ends[1]]
    eqs, ineqs, ujs, xjs = [], [], [], []
    for j, col in enumerate(cols):
        u = col[:a]
        P: list = [None] * npts
        for k in ground:
            P[k] = ca.DM(construction.points[k])
        for i, k in enumerate(free):
            P[k] = col[a + 2 * i:a + 2 * i + 2]
        ujs.append(u / ca.DM(scale))
        xjs.append(ca.vertcat(*[P[k] for k in moving_joints]) / construction.longest)
        if 0 < j < knots - 1:
            e, g = _rows(construction, u, P, sg, margin)
            eqs.append(e)
            ineqs.append(g)
    Uk, Xk = ca.horzcat(*ujs), ca.horzcat(*xjs)
    steps = knots - 1
    objective = steps ** 3 * (ca.sumsqr(Uk[:, 2:] - 2 * Uk[:, 1:-1] + Uk[:, :-2]) + ca.sumsqr(Xk[:, 2:] - 2 * Xk[:, 1:-1] + Xk[:, :-2]))
    g = ca.vertcat(*eqs, *ineqs)
    n_eq = int(ca.vertcat(*eqs).numel())
    solver = ca.nlpsol("linkage_natural", "ipopt", {"x": ca.vec(W), "f": objective, "g": g},
                       {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-9,
                        "ipopt.max_cpu_time": max_cpu_s, "ipopt.linear_solver": "mumps"})
    x0 = np.concatenate([np.concatenate([x0_inputs[j], X0[j, free].ravel()]) for j in range(1, knots - 1)])
    lbg = np.concatenate([np.zeros(n_eq), np.zeros(int(g.numel()) - n_eq)])
    ubg = np.concatenate([np.zeros(n_eq), np.full(int(g.numel()) - n_eq, np.inf)])
    sol = solver(x0=x0, lbg=lbg, ubg=ubg)
    stats = solver.stats()
    inner = np.asarray(sol["x"]).reshape(knots - 2, per)[:, :a]
    status = str(stats.get("return_status"))
    return np.vstack([x0_inputs[:1], inner, x0_inputs[-1:]]), status, int(stats.get("iter_count", 0)), float(sol["f"])

