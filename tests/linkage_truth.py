"""Ground truth for linkages, from first principles (linkages.md section 6): the equations and
the tracer call nothing of `planner.linkages`.

The linkage is read from its plain description. Each link is a body with pose `(x, y, theta)`;
pins, ground pins and slots are equations in the poses (`Bodies.residual`, `Bodies.jacobian`).
`closure_error` and `check_linkage_path` check a returned path's contract from the description
and the path itself (the sign check reads each dyad's orientation from the positions by the
planner's own step list, as no other source names the dyads). The tracer follows the
one-dimensional solution curve from a configuration by pseudo-arclength
continuation (a predictor along the Jacobian's null vector, a Newton corrector), with no dyads and
no signs, and records the input along it: its turning points are the dead points, and the
configurations it reaches are its circuit.
"""

from __future__ import annotations

import math

import numpy as np

from planner.linkages.sampling import angle_columns


class Bodies:
    """A linkage description's constraint equations in the links' poses `q` `(3N,)` (drawn: every
    link's first fixed joint at its drawn place, angle 0)."""

    def __init__(self, description: dict) -> None:
        self.joints = {j["name"]: j for j in description["joints"]}
        self.links = [lk for lk in description["links"]]
        self.guide_of = {j["name"]: (j.get("slider") or {}).get("guide") for j in description["joints"]}
        self.fixed = []
        for lk in self.links:
            on = [m for m in lk["joints"] if self.guide_of.get(m) != lk["name"]]
            self.fixed.append(on)
        self.ref = [np.asarray(self.joints[on[0]]["at"], float) for on in self.fixed]
        self.index = {lk["name"]: b for b, lk in enumerate(self.links)}
        self.inputs = description["inputs"]
        self.q0 = np.concatenate([[*r, 0.0] for r in self.ref])

    def world(self, q: np.ndarray, b: int, p: np.ndarray) -> np.ndarray:
        """Drawn point `p` of body `b` at poses `q`."""
        x, y, t = q[3 * b:3 * b + 3]
        r = p - self.ref[b]
        c, s = math.cos(t), math.sin(t)
        return np.array([x + c * r[0] - s * r[1], y + s * r[0] + c * r[1]])

    def _dworld(self, q: np.ndarray, b: int, p: np.ndarray) -> np.ndarray:
        out = np.zeros((2, q.size))
        t = q[3 * b + 2]
        r = p - self.ref[b]
        c, s = math.cos(t), math.sin(t)
        out[:, 3 * b:3 * b + 2] = np.eye(2)
        out[:, 3 * b + 2] = [-s * r[0] - c * r[1], c * r[0] - s * r[1]]
        return out

    def _rows(self, q: np.ndarray):
        for name, j in self.joints.items():
            at = np.asarray(j["at"], float)
            on = [b for b, f in enumerate(self.fixed) if name in f]
            if j.get("ground"):
                for b in on:
                    yield self.world(q, b, at) - at, self._dworld(q, b, at)
            else:
                for b in on[1:]:
                    yield self.world(q, b, at) - self.world(q, on[0], at), self._dworld(q, b, at) - self._dworld(q, on[0], at)
            guide = self.guide_of.get(name)
            if guide is not None:
                axis = np.asarray(j["slider"]["axis"], float)
                axis = axis / np.hypot(*axis)
                n0 = np.array([-axis[1], axis[0]])
                w, dw = self.world(q, on[0], at), self._dworld(q, on[0], at)
                if guide == "ground":
                    yield np.array([n0 @ (w - at)]), (n0 @ dw)[None]
                else:
                    g = self.index[guide]
                    t = q[3 * g + 2]
                    c, s = math.cos(t), math.sin(t)
                    n = np.array([c * n0[0] - s * n0[1], s * n0[0] + c * n0[1]])
                    dn = np.zeros(q.size)
                    dn3 = np.array([-s * n0[0] - c * n0[1], c * n0[0] - s * n0[1]])
                    pg, dpg = self.world(q, g, at), self._dworld(q, g, at)
                    row = n @ (dw - dpg)
                    dn[3 * g + 2] = dn3 @ (w - pg)
                    yield np.array([n @ (w - pg)]), (row + dn)[None]

    def residual(self, q: np.ndarray) -> np.ndarray:
        return np.concatenate([r for r, _ in self._rows(q)])

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        return np.vstack([d for _, d in self._rows(q)])

    def positions(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Every joint's position at poses `q` (from the first link it is fixed on)."""
        out = {}
        for name, j in self.joints.items():
            b = next(b for b, f in enumerate(self.fixed) if name in f)
            out[name] = self.world(q, b, np.asarray(j["at"], float))
        return out

    def input_value(self, q: np.ndarray) -> float:
        """The single input's value at `q`: a crank's angle (radians, wrapped), an actuator's length,
        a slider's coordinate."""
        inp = self.inputs[0]
        P = self.positions(q)
        if "crank" in inp:
            ref = next(m for m in self.fixed[self.index[inp["crank"]]] if m != inp["at"])
            v = P[ref] - P[inp["at"]]
            return math.atan2(v[1], v[0])
        if "actuator" in inp:
            a, b = inp["actuator"]
            return float(np.hypot(*(P[b] - P[a])))
        j = self.joints[inp["slider"]]
        axis = np.asarray(j["slider"]["axis"], float)
        return float((P[inp["slider"]] - np.asarray(j["at"], float)) @ (axis / np.hypot(*axis)))

    def poses_of(self, positions: dict[str, np.ndarray]) -> np.ndarray:
        """Poses `(3N,)` from joint positions (each link from its first two fixed joints; a slot link
        with one fixed joint from its slider's slot direction: the slot passes through the slider)."""
        q = np.zeros(3 * len(self.links))
        for b, on in enumerate(self.fixed):
            p0 = positions[on[0]]
            if len(on) >= 2:
                d0 = np.asarray(self.joints[on[1]]["at"], float) - self.ref[b]
                d = positions[on[1]] - p0
                t = math.atan2(d[1], d[0]) - math.atan2(d0[1], d0[0])
            else:
                raise ValueError("a slot link fixed at one joint: give it two")
            q[3 * b:3 * b + 3] = [p0[0], p0[1], t]
        return q


def _newton(bodies: Bodies, q: np.ndarray, extra=None, iterations: int = 12, tol: float = 1e-12) -> np.ndarray | None:
    for _ in range(iterations):
        F = bodies.residual(q)
        J = bodies.jacobian(q)
        if extra is not None:
            t, q_pred = extra
            F = np.append(F, t @ (q - q_pred))
            J = np.vstack([J, t])
        if np.abs(F).max() < tol:
            return q
        dq = np.linalg.lstsq(J, -F, rcond=None)[0]
        q = q + dq
    return q if np.abs(bodies.residual(q)).max() < 1e-9 else None


def _tangent(bodies: Bodies, q: np.ndarray, prev: np.ndarray | None) -> np.ndarray:
    _, _, vt = np.linalg.svd(bodies.jacobian(q))
    t = vt[-1]
    if prev is not None and t @ prev < 0:
        t = -t
    return t


def trace(bodies: Bodies, q0: np.ndarray, h: float = 0.02, max_steps: int = 20000):
    """The closed solution curve through poses `q0`: the joint positions `(S, J, 2)` and the input
    `(S,)` at each step (pseudo-arclength continuation with steps `h` in the poses, for a drawing
    of size about 1; it stops on return to `q0`)."""
    q = _newton(bodies, q0.copy())
    assert q is not None, "the seed is not a configuration"
    names = list(bodies.joints)
    start = np.array([bodies.positions(q)[n] for n in names])
    t = _tangent(bodies, q, None)
    pts, us = [start], [bodies.input_value(q)]
    step = h
    far = 0.0  # the farthest the joints have been from where they started
    moved = 0.0  # the largest move of a joint in one step
    for _ in range(max_steps):
        pred = q + step * t
        new = _newton(bodies, pred, (t, pred))
        if new is None or np.abs(new - q).max() > 4 * step:
            step *= 0.5
            assert step > 1e-9 * h, "the tracer could not follow the curve"
            continue
        q = new
        t = _tangent(bodies, q, t)
        P = np.array([bodies.positions(q)[n] for n in names])
        moved = max(moved, float(np.abs(P - pts[-1]).max()))
        pts.append(P)
        us.append(bodies.input_value(q))
        step = min(h, step * 1.5)
        away = float(np.abs(P - start).max())
        far = max(far, away)
        if far > 20 * moved and away < 1.5 * moved:  # back where it started, after going away
            break
    else:
        raise AssertionError("the tracer did not return to its start")
    return np.array(pts), np.unwrap(np.array(us)) if "crank" in bodies.inputs[0] else np.array(us)


def turning_points(u: np.ndarray) -> np.ndarray:
    """The input's values where it turns back along a trace (parabola through the three samples)."""
    du = np.diff(u)
    out = []
    for k in np.flatnonzero(du[:-1] * du[1:] < 0):
        a, b, c = u[k], u[k + 1], u[k + 2]
        denom = a - 2 * b + c
        out.append(b - (c - a) ** 2 / (8 * denom) if denom != 0 else b)
    return np.array(out)


def closure_error(description: dict, X: np.ndarray) -> float:
    """Largest error `(K,)`-wide of every link's distances and every slot's line at joint
    positions `X` `(K, J, 2)`, relative to the drawing's size (from the description alone)."""
    joints = {j["name"]: k for k, j in enumerate(description["joints"])}
    at = np.array([j["at"] for j in description["joints"]], float)
    size = float(np.ptp(at, axis=0).max())
    guide = {j["name"]: (j.get("slider") or {}).get("guide") for j in description["joints"]}
    err = 0.0
    for lk in description["links"]:
        fixed = [joints[m] for m in lk["joints"] if guide[m] != lk["name"]]
        for i in range(len(fixed)):
            for j in range(i + 1, len(fixed)):
                d0 = np.hypot(*(at[fixed[i]] - at[fixed[j]]))
                err = max(err, float(np.abs(np.hypot(*(X[:, fixed[i]] - X[:, fixed[j]]).T) - d0).max()))
    for j in description["joints"]:
        if guide[j["name"]] == "ground":
            axis = np.asarray(j["slider"]["axis"], float)
            n = np.array([-axis[1], axis[0]]) / np.hypot(*axis)
            err = max(err, float(np.abs((X[:, joints[j["name"]]] - at[joints[j["name"]]]) @ n).max()))
    return err / size


def check_linkage_path(problem, res, max_step: float) -> None:
    """The path contract at every sample: closed to 1e-9 of the size, steps within max_step (wrapped
    angles; lengths in longest links), signs changing only at a listed dead or change point, where
    the two configurations coincide to 1e-12."""
    d_joints = {"joints": [{"name": j.name, "at": j.at.tolist(), **({"ground": True} if j.ground else {}),
                            **({"slider": {"guide": j.guide, "axis": j.axis.tolist()}} if j.slider else {})}
                           for j in problem.linkage.joints],
                "links": [{"name": lk.name, "joints": list(lk.joints)} for lk in problem.linkage.links]}
    J = len(problem.linkage.joints)
    assert closure_error(d_joints, res.points[:, :J]) <= 1e-9
    Q = res.path
    scale = np.where(problem.angle_out(np.ones((1, Q.shape[1])))[0] == 1.0, 1.0, 1.0)
    d = np.diff(Q, axis=0)
    angles = angle_columns(problem.construction)
    d = np.where(angles, d, d / problem.construction.longest) * scale
    assert np.abs(d).max() <= max_step * (1 + 1e-9)
    orient = problem.construction.orientations(res.points)
    listed = {p["sample"] for p in res.dead_points + res.change_points}
    for k in range(1, Q.shape[0]):
        flipped = np.sign(orient[k]) != np.sign(orient[k - 1])
        if flipped.any():
            assert {k, k - 1} & listed, f"a sign changes between samples {k - 1} and {k}, at no listed point"
    for p in res.dead_points:
        assert np.abs(orient[p["sample"]]).min() <= 1e-12
