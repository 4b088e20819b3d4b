"""Dynamics of linkages (linkages.md section 5, api.md "Linkages" and "Dynamics"), against oracles
that share nothing with the virtual-power code: the static torque as the derivative of the
potential energy (central differences of exact positions), the slider-crank's two-force rod, the
Newton-Euler system's own input forces, the whole mechanism's force and moment balance, the
energy balance at every sample of a timed motion, and a forward simulation of a four-bar under
the computed torque; then torque limits in the timing and over HTTP."""

from __future__ import annotations

import numpy as np
import pytest

import refine
from planner.linkages import linkage_example
from planner.linkages.arclength import path_rates
from planner.linkages.dynamics import LinkageInertia, inverse_dynamics, newton_euler
from planner.linkages.problem import LinkageProblem
from planner.linkages.sampling import unit_scale
from service.http.app import create_app
from service.settings import Settings
from tests.strict import StrictClient

GRAVITY = np.array([0.0, -9.81])
EXAMPLES = ["four-bar", "slider-crank", "inverted-slider-crank", "watt-i", "watt-ii", "stephenson-iii", "jansen", "klann"]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The planar cross product over the last axis (x, y)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _masses(problem: LinkageProblem, rng: np.random.Generator) -> dict:
    """Seeded mass properties on every link with two fixed joints, and a point mass at a moving joint."""
    L = problem.linkage
    out = {}
    for lk in L.links:
        if len(L.fixed(lk)) >= 2:
            out[lk.name] = {"mass": float(rng.uniform(0.5, 3.0)), "com": [float(rng.uniform(0.2, 0.8)),
                                                                           float(rng.uniform(-0.2, 0.2))],
                            "inertia": float(rng.uniform(0.01, 0.2))}
    moving = [j.name for j in L.joints if not j.ground]
    out[moving[-1]] = {"mass": 0.7}
    return out


def _com_positions(problem: LinkageProblem, masses: dict, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres of mass `(K, M, 2)` and masses `(M,)` from the joints' positions alone (a link's first
    two fixed joints give its frame; a point mass sits at its joint)."""
    L = problem.linkage
    cs, ms = [], []
    for name, entry in masses.items():
        if name in {lk.name for lk in L.links}:
            a, b = (L.index(j) for j in L.fixed(L.link(name))[:2])
            v = X[:, b] - X[:, a]
            perp = np.stack([-v[:, 1], v[:, 0]], axis=1)
            cs.append(X[:, a] + entry["com"][0] * v + entry["com"][1] * perp)
        else:
            cs.append(X[:, L.index(name)])
        ms.append(entry["mass"])
    return np.stack(cs, axis=1), np.array(ms)


def _static(problem: LinkageProblem, inertia: LinkageInertia, u: np.ndarray):
    c = problem.construction
    X, _ = c.positions(u)
    zeros = np.zeros_like(X)
    return inverse_dynamics(c, inertia, u, np.broadcast_to(c.drawn_signs, (u.shape[0], len(c.signed))), X, zeros,
                            np.zeros((u.shape[0], len(problem.linkage.links))), np.zeros_like(u)), X


@pytest.mark.parametrize("name", EXAMPLES)
def test_the_static_torque_is_the_derivative_of_the_potential_energy(name, rng):
    problem = LinkageProblem.of({"mechanism": linkage_example(name)})
    c = problem.construction
    masses = _masses(problem, rng)
    inertia = LinkageInertia.of(c, masses, GRAVITY.tolist())
    span = 0.6 if problem.linkage.inputs[0].kind == "crank" else 0.1 * c.longest
    u = problem.drawn.u + rng.uniform(-span, span, size=(40, 1))
    ok = (c.positions(u)[1] > 1e-3 * c.longest ** 4).all(axis=1) & (np.abs(c.orientations(c.positions(u)[0])) > 1e-2).all(axis=1)
    u = u[ok][:6]
    dyn, X = _static(problem, inertia, u)
    h = 1e-5 * (1.0 if problem.linkage.inputs[0].kind == "crank" else c.longest)

    def energy(v):
        com, m = _com_positions(problem, masses, c.positions(v)[0])
        return -(m[None, :, None] * com * GRAVITY).sum(axis=(1, 2))

    want = (energy(u + h) - energy(u - h)) / (2 * h)
    assert np.allclose(dyn.forces[:, 0], want, rtol=1e-6, atol=1e-6 * np.abs(want).max())
    # Newton-Euler, solved as one system, gives the same input force, and the mechanism as a whole
    # is in balance: the ground's pull at its pins and slots holds the weight, forces and moments
    reactions, forces = newton_euler(c, inertia, X, np.zeros_like(X), np.zeros((u.shape[0], len(problem.linkage.links))))
    assert np.allclose(forces, dyn.forces, rtol=1e-9, atol=1e-9 * np.abs(want).max())
    L = problem.linkage
    com, m = _com_positions(problem, masses, X)
    weight = np.broadcast_to(m.sum() * GRAVITY, (u.shape[0], 2))
    moment = (_cross(com, m[None, :, None] * GRAVITY)).sum(axis=1)
    ground_force, ground_moment = np.zeros_like(weight), np.zeros_like(moment)
    for r, (joint, link) in enumerate(dyn.pins):
        j = L.joints[L.index(joint)]
        if j.ground or (j.slider and j.guide == "ground"):
            ground_force += reactions[:, r]
            ground_moment += _cross(X[:, L.index(joint)], reactions[:, r])
    scale = np.abs(weight).max()
    torque_on_ground = 0.0 if L.inputs[0].kind != "crank" or L.inputs[0].against != "ground" else -dyn.forces[:, 0]
    assert np.allclose(ground_force + weight, 0.0, atol=1e-8 * scale)
    assert np.allclose(ground_moment + moment - torque_on_ground, 0.0, atol=1e-8 * scale * c.longest)


def test_a_load_on_the_slider_goes_through_the_rod_as_a_two_force_member():
    problem = LinkageProblem.of({"mechanism": linkage_example("slider-crank")})
    c = problem.construction
    inertia = LinkageInertia.of(c, {}, None, [{"point": "B", "force": [-50.0, 0.0]}])
    u = problem.drawn.u + np.linspace(-0.5, 0.5, 5)[:, None]
    dyn, X = _static(problem, inertia, u)
    L = problem.linkage
    a, b = L.index("A"), L.index("B")
    rod = X[:, b] - X[:, a]
    at_b = dyn.reactions[:, [p == ("B", "rod") for p in dyn.pins].index(True)]
    assert np.allclose(_cross(rod, at_b), 0.0, atol=1e-9 * 50 * c.longest)  # along the rod
    assert np.allclose(at_b[:, 0], -50.0)  # its share along the slot holds the load
    h = 1e-6
    vb = (c.positions(u + h)[0][:, b] - c.positions(u - h)[0][:, b]) / (2 * h)
    assert np.allclose(dyn.forces[:, 0], -(vb @ np.array([-50.0, 0.0])), rtol=1e-6)  # the crank's torque balances it


def _timed(name: str, goal_offset: float, rng: np.random.Generator, max_step: float = 0.02, torque: float | None = None):
    m = linkage_example(name)
    p0 = LinkageProblem.of({"mechanism": m})
    masses = _masses(p0, rng)
    m = dict(m, inertia=masses, gravity=GRAVITY.tolist())
    problem = LinkageProblem.of({"mechanism": m, "goal": {"joints": {"crank": p0.drawn.u + goal_offset}}})
    res = problem.plan(max_step)
    c = problem.construction
    n = len(problem.coordinates)
    out = refine.refine_linkage(c, res, (np.full(n, 2.0), np.full(n, 4.0)), inertia=problem.inertia,
                                torque=None if torque is None else np.array([torque]))
    return problem, res, masses, out


@pytest.mark.parametrize("name", ["four-bar", "watt-ii", "slider-crank", "crank-shaper"])
def test_the_energy_balance_holds_at_every_sample_of_a_timed_motion(name, rng):
    problem, res, masses, out = _timed(name, 2.0, rng)
    assert out.dynamics is not None and not out.dynamics.singular.any()
    c = problem.construction
    rates = path_rates(c, res.path[:, :1], res.signs, res.path, res.points)
    sd = np.sqrt(((out.velocities / unit_scale(c)) ** 2).sum(axis=1))  # the path speed: |q_s| = 1 in its metric
    L = problem.linkage
    kinetic = np.zeros(res.path.shape[0])
    for name_b, entry in masses.items():  # the kinetic energy from the points' velocities
        if name_b in {lk.name for lk in L.links}:
            a, b = (L.index(j) for j in L.fixed(L.link(name_b))[:2])
            v = res.points[:, b] - res.points[:, a]
            dv = (rates.dX[1][:, b] - rates.dX[1][:, a]) * sd[:, None]
            dperp = np.stack([-dv[:, 1], dv[:, 0]], axis=1)
            vc = rates.dX[1][:, a] * sd[:, None] + entry["com"][0] * dv + entry["com"][1] * dperp
            omega = _cross(v, dv) / (v ** 2).sum(axis=1)
            kinetic += 0.5 * entry["mass"] * (vc ** 2).sum(axis=1) + 0.5 * entry["inertia"] * omega ** 2
        else:
            vj = rates.dX[1][:, L.index(name_b)] * sd[:, None]
            kinetic += 0.5 * entry["mass"] * (vj ** 2).sum(axis=1)
    com, m = _com_positions(problem, masses, res.points)
    potential = -(m[None, :, None] * com * GRAVITY).sum(axis=(1, 2))
    work = np.concatenate([[0.0], np.cumsum(0.5 * (out.dynamics.power[1:, 0] + out.dynamics.power[:-1, 0])
                                            * np.diff(out.times))])
    energy = kinetic + potential - kinetic[0] - potential[0]
    scale = np.abs(out.dynamics.power[:, 0]).max() * out.times[-1]
    assert np.abs(energy - work).max() < 0.01 * scale, (np.abs(energy - work).max(), scale)
    assert abs(kinetic[-1]) < 1e-9 * scale and abs(kinetic[0]) < 1e-9 * scale  # at rest at both ends


def test_a_forward_simulation_under_the_computed_torque_reproduces_the_motion(rng):
    """The four-bar's equation of motion, M(u) u'' + M'(u) u'^2 / 2 + V'(u) = tau, with M and V from
    central differences of exact positions, integrated from each sample to the next under the
    torque interpolated between them, lands on the next sample."""
    problem, res, masses, out = _timed("four-bar", 2.0, rng, max_step=0.005)
    c = problem.construction
    L = problem.linkage
    h = 1e-5

    def mass_and_potential(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        X0, Xp, Xm = (c.positions(v[:, None])[0] for v in (u, u + h, u - h))
        M = np.zeros(u.size)
        for name, entry in masses.items():
            if name in {lk.name for lk in L.links}:
                a, b = (L.index(j) for j in L.fixed(L.link(name))[:2])
                angle = [np.arctan2(*(X[:, b] - X[:, a])[:, ::-1].T) for X in (Xp, Xm)]
                w = np.angle(np.exp(1j * (angle[0] - angle[1]))) / (2 * h)
                M += entry["inertia"] * w ** 2
        cp, m = _com_positions(problem, masses, Xp)
        cm, _ = _com_positions(problem, masses, Xm)
        M += (m[None, :] * (((cp - cm) / (2 * h)) ** 2).sum(axis=2)).sum(axis=1)
        com, _ = _com_positions(problem, masses, X0)
        V = -(m[None, :, None] * com * GRAVITY).sum(axis=(1, 2))
        return M, V

    def accel(u: float, w: float, tau: float) -> float:
        us = np.array([u - h, u, u + h])
        M, V = mass_and_potential(us)
        dM, dV = (M[2] - M[0]) / (2 * h), (V[2] - V[0]) / (2 * h)
        return (tau - 0.5 * dM * w * w - dV) / M[1]

    t, u, w = out.times, res.path[:, 0], out.velocities[:, 0]
    tau = out.dynamics.forces[:, 0]
    worst = 0.0
    for k in range(0, t.size - 1, max(1, (t.size - 1) // 12)):  # a dozen steps along the motion
        dt = t[k + 1] - t[k]
        x, v = u[k], w[k]
        steps = 8
        for i in range(steps):  # RK4, the torque linear in time between the samples
            ta = tau[k] + (tau[k + 1] - tau[k]) * i / steps
            tm = tau[k] + (tau[k + 1] - tau[k]) * (i + 0.5) / steps
            tb = tau[k] + (tau[k + 1] - tau[k]) * (i + 1) / steps
            d = dt / steps
            k1 = (v, accel(x, v, ta))
            k2 = (v + 0.5 * d * k1[1], accel(x + 0.5 * d * k1[0], v + 0.5 * d * k1[1], tm))
            k3 = (v + 0.5 * d * k2[1], accel(x + 0.5 * d * k2[0], v + 0.5 * d * k2[1], tm))
            k4 = (v + d * k3[1], accel(x + d * k3[0], v + d * k3[1], tb))
            x += d / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            v += d / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        worst = max(worst, abs(x - u[k + 1]) / max(abs(u[k + 1] - u[k]), 1e-12))
    assert worst < 0.02, worst


def test_torque_limits_are_kept_at_every_sample_and_are_active():
    rng = np.random.default_rng(7)
    problem, res, _, free = _timed("four-bar", 2.0, rng)
    peak = float(np.nanmax(np.abs(free.dynamics.forces)))
    rng = np.random.default_rng(7)
    _, _, _, held = _timed("four-bar", 2.0, rng, torque=0.8 * peak)
    assert np.nanmax(np.abs(held.dynamics.forces)) <= 0.8 * peak * (1 + 1e-9)
    assert held.times[-1] > free.times[-1]
    assert any(r["limit"] == "torque" for r in held.active)


@pytest.fixture(scope="module")
def client():
    with StrictClient(create_app(Settings(workers=1))) as c:
        yield c


def _body(**extra) -> dict:
    m = linkage_example("slider-crank")
    m.update(inertia={"crank": {"mass": 1.0, "com": [0.5, 0.0], "inertia": 0.01},
                      "rod": {"mass": 2.0, "com": [0.5, 0.0], "inertia": 0.05}, "B": {"mass": 3.0}},
             gravity=[0.0, -9.81])
    return {"mechanism": m, "goal": {"joints": {"crank": 3.0}}, "include": ["reactions", "torques"],
            "limits": {"velocity": 2.0, "acceleration": 5.0, "torque": 20.0}, **extra}


def test_a_linkage_refinement_carries_its_dynamics_and_exports_them(client):
    r = client.post("/v1/refine", json=_body())
    assert r.status_code == 200, r.text
    d = r.json()["dynamics"]
    assert d["actuated"] == ["crank"] and d["least_norm"] is False
    assert d["pins"] == [["O", "crank"], ["A", "crank"], ["A", "rod"], ["B", "rod"]]
    K = len(r.json()["path"])
    assert np.array(d["torques"]).shape == (K, 1) and np.array(d["reactions"]).shape == (K, 4, 2)
    assert np.abs(np.array(d["torques"])).max() <= 20.0
    assert d["motors"][0]["joint"] == "crank" and 0 < d["motors"][0]["peak_torque"] <= 20.0
    assert any(a["limit"] == "torque" and a["joint"] == "crank" for a in d["active"])
    csv = client.post("/v1/refine?format=csv", json=_body()).text.splitlines()
    assert csv[0].split(",")[-1] == "tau_crank"
    motor = client.post("/v1/refine?format=motor_csv&joint=crank&value=torque", json=_body())
    assert motor.status_code == 200
    assert np.allclose(np.array([line.split(",") for line in motor.text.split()], dtype=float)[:, 1],
                       np.array(d["torques"])[:, 0])
    traj = client.post("/v1/refine?format=joint_trajectory", json=_body()).json()
    assert traj["points"][3]["effort"][0] == pytest.approx(d["torques"][3][0]) and traj["points"][3]["effort"][1] == 0


def test_a_torque_limit_through_a_dead_point_is_422_naming_it(client):
    m = linkage_example("four-bar")
    m["inputs"] = [{"name": "rocker", "crank": "rocker", "at": "O4"}]
    m["inertia"] = {"coupler": {"mass": 1.0, "com": [0.5, 0.0], "inertia": 0.1}}
    drawn = LinkageProblem.of({"mechanism": linkage_example("four-bar") | {"inputs": m["inputs"]}}).drawn
    body = {"mechanism": m, "goal": {"inputs": {"rocker": drawn.u}, "signs": {"A": -drawn.signs[0]}},
            "limits": {"velocity": 1.0, "acceleration": 1.0, "torque": 5.0}}
    r = client.post("/v1/refine", json=body)
    assert r.status_code == 422, r.text
    detail = r.json()["detail"][0]
    assert detail["loc"][-2:] == ["limits", "torque"]
    assert "dead point of its input at rocker = " in detail["msg"] and "joint 'A'" in detail["msg"]
    body["limits"].pop("torque")
    r = client.post("/v1/refine", json=body)
    assert r.status_code == 200, r.text
    d = r.json()["dynamics"]
    assert d["singular"] and all(row[0] is None for row in (d["torques"][i] for i in d["singular"]))


@pytest.mark.parametrize("mechanism, limits, field, match", [
    ({"inertia": {"nope": {"mass": 1.0}}}, None, "mechanism.inertia", "names 'nope', which is neither a link nor a joint"),
    ({"inertia": {"crank": {"mass": 1.0}}}, None, "mechanism.inertia.crank", "for a link"),
    ({"inertia": None, "gravity": [0, -9.81]}, None, "mechanism.inertia", "give `mechanism.inertia` too"),
    ({"loads": [{"point": "Z", "force": [1, 0]}]}, None, "mechanism.loads[0].point", "neither a joint nor a coupler point"),
    ({"loads": [{"link": "Z", "torque": 1}]}, None, "mechanism.loads[0].link", "not a link of this linkage"),
    ({"loads": [{"between": ["A", "A"], "force": 1}]}, None, "mechanism.loads[0].between", "must name two joints"),
    ({}, {"velocity": 1.0, "acceleration": 1.0, "torque": {"nope": 1.0}}, "limits.torque", "'nope', which is not an input"),
    ({"inertia": None, "gravity": None}, {"velocity": 1.0, "acceleration": 1.0, "torque": 1.0}, "limits.torque",
     "need the mechanism's `inertia`"),
])
def test_bad_linkage_dynamics_are_422_naming_the_field(client, mechanism, limits, field, match):
    body = _body()
    body["mechanism"] = {k: v for k, v in {**body["mechanism"], **mechanism}.items() if v is not None}
    if limits is not None:
        body["limits"] = limits
    r = client.post("/v1/refine", json=body)
    assert r.status_code == 422, r.text
    detail = r.json()["detail"][0]
    assert match in detail["msg"]
    assert ".".join(str(x) for x in detail["loc"] if x != "body").replace(".[", "[").startswith(field.split("[")[0])


def _kinematics(problem: LinkageProblem, res, out):
    """The timed motion's points' velocities and accelerations `(K, P, 2)` and the links' angular
    rates and accelerations `(K, B)`, from the path's rates in its length and the path speed."""
    c = problem.construction
    a, B = len(problem.linkage.inputs), len(problem.linkage.links)
    rates = path_rates(c, res.path[:, :a], res.signs, res.path, res.points)
    sd = np.sqrt(((out.velocities / unit_scale(c)) ** 2).sum(axis=1))
    sdd = np.gradient(sd * sd, rates.s) / 2.0  # d(sd^2)/ds = 2 sdd
    v = rates.dX[1] * sd[:, None, None]
    acc = rates.dX[1] * sdd[:, None, None] + rates.ddX[1] * (sd * sd)[:, None, None]
    w = rates.dQ[1][:, a:a + B] * sd[:, None]
    alpha = rates.dQ[1][:, a:a + B] * sdd[:, None] + rates.ddQ[1][:, a:a + B] * (sd * sd)[:, None]
    return v, acc, w, alpha


@pytest.mark.parametrize("name", ["four-bar", "watt-ii", "inverted-slider-crank", "scotch-yoke", "crank-shaper"])
def test_the_power_balance_holds_at_every_sample_and_every_body_is_in_balance(name, rng):
    """At every sample the input's power is the rate of the kinetic and potential energy (computed
    from the motion along the path, not the inputs' partial rates), to 1e-6 of the peak power; and
    with the pins' reactions and the input's torque every body's Newton-Euler equations hold to
    1e-9 (assembled here, body by body)."""
    problem, res, masses, out = _timed(name, 2.0, rng)
    c, L = problem.construction, problem.linkage
    v, acc, w, alpha = _kinematics(problem, res, out)
    inertia = problem.inertia
    dyn = inverse_dynamics(c, inertia, res.path[:, :1], res.signs, res.points, acc, alpha, out.velocities[:, :1])
    fp = np.array([c.angle_points(lk.name) for lk in L.links])

    def com(arr):
        a0, b0 = arr[:, fp[:, 0]], arr[:, fp[:, 1]]
        d = b0 - a0
        return a0 + inertia.com[:, 0, None] * d + inertia.com[:, 1, None] * np.stack([-d[..., 1], d[..., 0]], axis=-1)

    vc, ac, xc = com(v), com(acc), com(res.points)
    m, moments = inertia.mass, inertia.inertia
    pm = inertia.point_mass
    rate = ((m[None, :, None] * (ac - GRAVITY) * vc).sum(axis=(1, 2)) + (moments * w * alpha).sum(axis=1)
            + (pm[None, :, None] * (acc - GRAVITY) * v).sum(axis=(1, 2)))
    power = dyn.power[:, 0]
    assert np.abs(power - rate).max() < 1e-6 * np.abs(power).max()
    # every body: the pins' pulls balance its inertia and weight, their moments and the motor's its rotation
    scale = float(np.abs(m[None, :, None] * (ac - GRAVITY)).max())
    inp = L.inputs[0]
    for b, lk in enumerate(L.links):
        force = m[b] * (ac[:, b] - GRAVITY)
        moment = moments[b] * alpha[:, b]
        for p in range(len(L.joints)):  # a point mass rides on the first link its joint is fixed on
            if pm[p] and L.links_of(L.joints[p].name)[0] == lk.name:
                force = force + pm[p] * (acc[:, p] - GRAVITY)
                moment = moment + _cross(res.points[:, p] - xc[:, b], pm[p] * (acc[:, p] - GRAVITY))
        pulls, turns = np.zeros_like(force), np.zeros_like(moment)
        for r, (joint, link) in enumerate(dyn.pins):
            if link == lk.name:
                pulls += dyn.reactions[:, r]
                turns += _cross(res.points[:, L.index(joint)] - xc[:, b], dyn.reactions[:, r])
        if inp.link == lk.name:
            turns += dyn.forces[:, 0]
        if inp.against == lk.name:
            turns -= dyn.forces[:, 0]
        assert np.abs(pulls - force).max() < 1e-9 * scale, lk.name
        assert np.abs(turns - moment).max() < 1e-9 * scale * c.longest, lk.name


def test_a_torque_limit_below_what_holds_the_mechanism_is_untimed_and_not_exported(client):
    body = _body(limits={"velocity": 2.0, "acceleration": 5.0, "torque": 0.01})
    r = client.post("/v1/refine", json=body)
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["status"] == "untimed" and "no feasible time parameterisation" in out["message"]
    assert out["times"][0] == 0 and out["times"][-1] == 1  # unit-duration placeholders, said so
    r = client.post("/v1/refine?format=csv", json=body)
    assert r.status_code == 422 and "this refinement is untimed" in r.json()["detail"][0]["msg"]
