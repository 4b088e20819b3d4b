"""The inverse dynamics of the closed chain (`planner.dynamics`) against oracles computed another
way (`tests/truth.py`): every link's Newton-Euler free-body equations with the pin forces as one
linear system, and the energy balance (the actuators' and the loads' power against the rate of
change of kinetic plus potential energy), on motions that keep the loop closed."""

from __future__ import annotations

import numpy as np
import pytest

import planner
from planner.dynamics import DynamicsError, Inertia, inverse_dynamics
from planner.random import random_configuration, random_lengths
from tests import truth


def _problem(n: int, rng: np.random.Generator, loads: bool = True):
    lengths = random_lengths(n, "connected", rng)
    links = [{"mass": float(rng.uniform(0.5, 2.0)), "com": rng.uniform(-0.3, 1.2, 2).tolist(),
              "inertia": float(rng.uniform(0.01, 0.2))} for _ in range(n)]
    points = {"P": (2, 0.4, 0.3), "Q": (n - 1, 0.7, -0.2)}
    extra = [{"point": "P", "force": rng.normal(size=2).tolist()}, {"link": 1, "torque": float(rng.normal())},
             {"point": "Q", "force": rng.normal(size=2).tolist()}] if loads else []
    inertia = Inertia.of(links, gravity=[0.3, -9.81], loads=extra, points=points)
    samples = []
    for _ in range(6):
        theta = random_configuration(lengths, rng)
        rates, acc = truth.consistent_motion(lengths, theta, rng)
        samples.append((theta, rates, acc))
    return lengths, inertia, links, points, extra, samples


def _truth_inputs(inertia: Inertia, points, extra):
    forces = [(points[x["point"]][0], points[x["point"]][1], points[x["point"]][2], x["force"]) for x in extra if "point" in x]
    return inertia.mass, inertia.com, inertia.inertia, inertia.gravity, forces, inertia.torques


@pytest.mark.parametrize("n", [4, 6, 10])
def test_torques_and_pin_forces_are_newton_eulers(n):
    rng = np.random.default_rng(n)
    lengths, inertia, links, points, extra, samples = _problem(n, rng)
    actuated = sorted(rng.choice(n, size=n - 3, replace=False).tolist())
    th, qd, qdd = (np.array(x) for x in zip(*samples, strict=True))
    out = inverse_dynamics(planner.Linkage(lengths), inertia, th, qd, qdd, actuated)
    for k, (theta, rates, acc) in enumerate(samples):
        if out.singular[k]:
            continue
        tau, pins = truth.newton_euler(lengths, theta, rates, acc, *_truth_inputs(inertia, points, extra), actuated)
        scale = max(1.0, float(np.abs(tau).max()), float(np.abs(pins).max()))
        np.testing.assert_allclose(out.torques[k], tau, atol=1e-9 * scale)
        np.testing.assert_allclose(out.reactions[k], pins, atol=1e-9 * scale)
    assert (~out.singular).sum() >= 4


@pytest.mark.parametrize("n, extra_motors", [(6, 0), (6, 2), (10, 3)])
def test_the_actuators_and_loads_power_is_the_energys_rate_of_change(n, extra_motors):
    rng = np.random.default_rng(100 + n + extra_motors)
    lengths, inertia, links, points, extra, samples = _problem(n, rng)
    actuated = sorted(rng.choice(n, size=n - 3 + extra_motors, replace=False).tolist())
    th, qd, qdd = (np.array(x) for x in zip(*samples, strict=True))
    out = inverse_dynamics(planner.Linkage(lengths), inertia, th, qd, qdd, actuated)
    assert out.least_norm == (extra_motors > 0)
    for k, (theta, rates, acc) in enumerate(samples):
        if out.singular[k]:
            continue
        joint_rates = np.array([rates[j] - rates[j - 1] if j else -rates[-1] for j in range(n)])  # theta_j - theta_{j-1}
        actuators = float(out.torques[k] @ joint_rates[actuated])
        loads = 0.0
        for x in extra:
            if "point" in x:
                link, al, nm = points[x["point"]]
                u = np.array([np.cos(theta[link]), np.sin(theta[link])])
                w = np.array([-u[1], u[0]])
                v = sum(lengths[j] * np.array([-np.sin(theta[j]), np.cos(theta[j])]) * rates[j] for j in range(link))
                v = v + lengths[link] * (al * w - nm * u) * rates[link]
                loads += float(np.asarray(x["force"]) @ v)
            else:
                loads += x["torque"] * rates[x["link"]]
        energy = truth.mechanical_energy_rate(lengths, theta, rates, acc, inertia.mass, inertia.com, inertia.inertia,
                                              inertia.gravity)
        assert actuators + loads == pytest.approx(energy, rel=1e-6, abs=1e-9 * (1 + abs(energy)))


def test_least_norm_torques_are_the_smallest_that_drive_the_motion():
    rng = np.random.default_rng(7)
    lengths, inertia, links, points, extra, samples = _problem(6, rng)
    theta, rates, acc = samples[0]
    actuated = [1, 2, 4, 5]
    out = inverse_dynamics(planner.Linkage(lengths), inertia, theta[None], rates[None], acc[None], actuated)
    # every solution is a particular one plus the null space of N^T B^T: compare with Newton-Euler's
    # torques for each choice of three of the four motors, which also drive the motion
    for drop in range(4):
        three = [j for c, j in enumerate(actuated) if c != drop]
        tau, _ = truth.newton_euler(lengths, theta, rates, acc, *_truth_inputs(inertia, points, extra), three)
        assert np.linalg.norm(out.torques[0]) <= np.linalg.norm(tau) + 1e-9


def test_too_few_motors_or_bad_inertia_are_refused_at_the_field():
    rng = np.random.default_rng(1)
    lengths, inertia, *_ = _problem(6, rng)
    th = random_configuration(lengths, rng)[None]
    with pytest.raises(DynamicsError, match=r"2 actuated joints cannot drive a chain of 6 links: its motion has n - 3 = 3"):
        inverse_dynamics(planner.Linkage(lengths), inertia, th, np.zeros_like(th), np.zeros_like(th), [1, 2])
    with pytest.raises(DynamicsError, match=r"`actuated` must be distinct joints 0 to 5, got \[1, 1, 2\]"):
        inverse_dynamics(planner.Linkage(lengths), inertia, th, np.zeros_like(th), np.zeros_like(th), [1, 1, 2])
    good = {"mass": 1.0, "com": [0.5, 0.0], "inertia": 0.1}
    with pytest.raises(DynamicsError, match=r"`mechanism.inertia\[1\].mass` is -1: it must be >= 0") as info:
        Inertia.of([good, dict(good, mass=-1.0), good, good])
    assert info.value.field == "mechanism.inertia[1].mass"
    with pytest.raises(DynamicsError, match=r"`mechanism.inertia\[0\].com` must have shape \(2,\)"):
        Inertia.of([dict(good, com=[0.5]), good, good, good])
    with pytest.raises(DynamicsError, match=r"`mechanism.loads\[0\].point` is 'X', not a coupler point \(known: P\)"):
        Inertia.of([good] * 4, loads=[{"point": "X", "force": [0, 1]}], points={"P": (1, 0.5, 0.0)})
    with pytest.raises(DynamicsError, match=r"`mechanism.loads\[0\].link` must be a moving link, 1 to 3, got 0"):
        Inertia.of([good] * 4, loads=[{"link": 0, "torque": 1.0}])


def test_a_singular_configuration_is_reported_not_answered():
    """A four-bar driven at joint 1 where links 2 and 3 are collinear: the motor cannot drive the
    chain there (the torque would be unbounded), so the sample is singular and has no torque."""
    # base 2 along +x, link 1 up, links 2 and 3 collinear on the line back to the origin
    p1 = np.array([2.0, 0.0])
    p2 = p1 + [0.0, 1.0]
    d = np.linalg.norm(p2)
    angle = np.arctan2(-p2[1], -p2[0])
    theta = np.array([0.0, np.pi / 2, angle, angle])
    lengths = np.array([2.0, 1.0, 0.5 * d, 0.5 * d])
    assert planner.closure_residual(lengths, theta) < 1e-12
    links = [{"mass": 1.0, "com": [0.5, 0.0], "inertia": 0.1}] * 4
    inertia = Inertia.of(links, gravity=[0.0, -9.81])
    out = inverse_dynamics(planner.Linkage(lengths), inertia, theta[None], np.zeros((1, 4)), np.zeros((1, 4)), [1])
    assert out.singular[0] and np.isnan(out.torques[0]).all()


def _four_bar_motion(t: float):
    """A crank-rocker whose crank (link 1) swings as 1.2 + 0.6 sin(2t): its link angles, rates and
    accelerations `(4,)` at time `t`, the rocker and coupler by circle intersection and the
    closure's velocity and acceleration rows (exact, not differenced)."""
    L = np.array([3.0, 1.0, 3.2, 2.4])
    c, cd, cdd = 1.2 + 0.6 * np.sin(2 * t), 1.2 * np.cos(2 * t), -2.4 * np.sin(2 * t)
    p1 = np.array([L[0], 0.0])
    p2 = p1 + L[1] * np.array([np.cos(c), np.sin(c)])
    d = np.linalg.norm(p2)  # p3 is L[3] from the origin and L[2] from p2, above the line
    a = (L[2] ** 2 - L[3] ** 2 + d * d) / (2 * d)
    h = np.sqrt(L[2] ** 2 - a * a)
    e = -p2 / d
    p3 = p2 + a * e + h * np.array([-e[1], e[0]])
    th = np.array([0.0, c, np.arctan2(*(p3 - p2)[::-1]), np.arctan2(*(-p3)[::-1])])
    w = lambda k: np.array([-np.sin(th[k]), np.cos(th[k])])  # noqa: E731
    uu = lambda k: np.array([np.cos(th[k]), np.sin(th[k])])  # noqa: E731
    A = np.column_stack([L[2] * w(2), L[3] * w(3)])
    rates = np.concatenate([[0.0, cd], np.linalg.solve(A, -L[1] * w(1) * cd)])
    bias = sum(L[k] * uu(k) * rates[k] ** 2 for k in (1, 2, 3)) - L[1] * w(1) * cdd
    acc = np.concatenate([[0.0, cdd], np.linalg.solve(A, bias)])
    return L, th, rates, acc


def test_a_forward_simulation_under_the_torques_reproduces_the_motion():
    """Integrating the closed chain's equations of motion (`tests.truth.forward_accelerations`,
    with Baumgarte's stabilisation, by scipy's solve_ivp) under the crank torque that
    `inverse_dynamics` gives along the motion brings the crank where the motion has it."""
    from scipy.integrate import solve_ivp

    L, th0, rates0, _ = _four_bar_motion(0.0)
    mass, com, inert = [0.0, 1.0, 2.5, 1.5], [(0.5, 0.0), (0.5, 0.0), (0.4, 0.2), (0.6, -0.1)], [0.0, 0.1, 2.0, 0.7]
    inertia = Inertia.of([{"mass": m, "com": list(c), "inertia": i} for m, c, i in zip(mass, com, inert, strict=True)],
                         gravity=[0.0, -9.81])
    linkage = planner.Linkage(L)

    def torque(t: float) -> np.ndarray:
        _, th, rates, acc = _four_bar_motion(t)
        tau = inverse_dynamics(linkage, inertia, th[None], rates[None], acc[None], [1]).torques[0, 0]
        return np.array([0.0, tau, 0.0, 0.0])

    def rhs(t, y):
        th, rates = y[:4], y[4:]
        acc = truth.forward_accelerations(L, th, rates, mass, com, inert, [0.0, -9.81], torque(t))
        return np.concatenate([rates, acc])

    sim = solve_ivp(rhs, (0.0, 2.0), np.concatenate([th0, rates0]), rtol=1e-10, atol=1e-12, dense_output=True)
    assert sim.success
    for t in np.linspace(0.0, 2.0, 9):
        _, th, rates, _ = _four_bar_motion(t)
        state = sim.sol(t)
        np.testing.assert_allclose(state[:4], th, atol=1e-6)
        np.testing.assert_allclose(state[4:], rates, atol=1e-5)


def _crank_rocker_refined(torque_share: float | None):
    """The viewer's crank-rocker driven by its crank to -60 degrees, in a horizontal plane (every
    torque inertial), refined and timed; with `torque_share`, the crank's torque limited to that
    share of its peak without a torque limit."""
    import refine

    mech = planner.Mechanism.from_pivots([[0, 0], [3, 0], [3.49, 1.94], [0.82, 0.57]], ["crank", "O2", "B", "A"])
    planned = mech.plan(None, {"joints": {"crank": np.radians(-60.0)}})
    links = [{"mass": 0.0, "com": [0.5, 0.0], "inertia": 0.0}, {"mass": 1.2, "com": [0.5, 0.0], "inertia": 0.9},
             {"mass": 2.0, "com": [0.5, 0.1], "inertia": 1.6}, {"mass": 0.5, "com": [0.5, 0.0], "inertia": 0.04}]
    inertia = Inertia.of(links)
    limits: dict = {"velocity": 2 * np.pi, "acceleration": 20 * np.pi}
    free = refine.refine(mech.linkage.lengths, planned.path, knots=40, limits=limits, inertia=inertia, actuated=[0])
    if torque_share is None:
        return mech, links, free, None
    limit = torque_share * float(np.abs(free.dynamics.torques).max())
    out = refine.refine(mech.linkage.lengths, planned.path, knots=40, limits=dict(limits, torque=limit), inertia=inertia,
                        actuated=[0])
    return mech, links, out, limit


def _reference_duration(mech, links, path, vmax, amax, limit, points=1500) -> float:
    """The traversal time of the fine-grid reference: one LP (scipy's HiGHS) over the squared
    path speeds x_i on `points` gridpoints of the path's joint-angle spline, maximising their sum
    (the time-optimal profile is the largest feasible one) under the velocity, acceleration and
    torque limits, the torque's coefficients from Newton-Euler (`tests.truth`)."""
    from scipy.interpolate import CubicSpline
    from scipy.optimize import linprog

    q = planner.joint_angles(path)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    keep = np.concatenate([[True], np.diff(s) > 1e-12])
    spline = CubicSpline(s[keep] / s[-1], q[keep])
    grid = np.linspace(0.0, 1.0, points)
    qs, d1, d2 = spline(grid), spline(grid, 1), spline(grid, 2)
    L = mech.linkage.lengths
    mass, com, inert = [x["mass"] for x in links], [x["com"] for x in links], [x["inertia"] for x in links]

    def tau(qq, qd, qdd):
        th = np.concatenate([[path[0, 0]], path[0, 0] + np.cumsum(qq[1:])])
        rates = np.concatenate([[0.0], np.cumsum(qd[1:])])
        acc = np.concatenate([[0.0], np.cumsum(qdd[1:])])
        return truth.newton_euler(L, th, rates, acc, mass, com, inert, [0.0, 0.0], [], np.zeros(4), [0])[0][0]

    zero = np.zeros(4)
    c = np.array([tau(qs[i], zero, zero) for i in range(points)])
    a = np.array([tau(qs[i], zero, d1[i]) for i in range(points)]) - c
    b = np.array([tau(qs[i], d1[i], d2[i]) for i in range(points)]) - c
    N = points - 1
    ds = np.diff(grid)
    # variables: x_0 .. x_N, u_0 .. u_{N-1}; x_{i+1} = x_i + 2 ds u_i; limits at both ends of each interval
    nx = N + 1
    A_ub, b_ub, A_eq, b_eq = [], [], [], []
    for i in range(N):
        row = np.zeros(nx + N)
        row[i], row[i + 1], row[nx + i] = 1.0, -1.0, 2 * ds[i]
        A_eq.append(row)
        b_eq.append(0.0)
        for k in (i, i + 1):
            for j in range(4):
                for sign in (1.0, -1.0):  # |q' u + q'' x| <= amax, |a u + b x + c| <= limit
                    row = np.zeros(nx + N)
                    row[k], row[nx + i] = sign * d2[k, j], sign * d1[k, j]
                    A_ub.append(row)
                    b_ub.append(amax)
            for sign in (1.0, -1.0):
                row = np.zeros(nx + N)
                row[k], row[nx + i] = sign * b[k], sign * a[k]
                A_ub.append(row)
                b_ub.append(limit - sign * c[k])
    bounds = [(0.0, float(min(vmax**2 / np.maximum(d1[k] ** 2, 1e-300).max(), 1e12))) for k in range(nx)] + [(None, None)] * N
    bounds[0] = bounds[N] = (0.0, 0.0)
    res = linprog(-np.concatenate([np.ones(nx), np.zeros(N)]), A_ub=np.array(A_ub), b_ub=np.array(b_ub),
                  A_eq=np.array(A_eq), b_eq=np.array(b_eq), bounds=bounds, method="highs")
    assert res.status == 0, res.message
    x = np.maximum(res.x[:nx], 0.0)
    return float(np.sum(2 * ds / np.maximum(np.sqrt(x[:-1]) + np.sqrt(x[1:]), 1e-300)))


def test_torque_limited_timing_is_within_1_percent_of_a_fine_grid_lp_and_keeps_the_limit_between_samples():
    mech, links, out, limit = _crank_rocker_refined(0.5)
    assert out.metrics["timing"] == "topp_ra" and out.metrics["torque_limited"]
    reference = _reference_duration(mech, links, out.path, 2 * np.pi, 20 * np.pi, limit)
    print(f"duration {out.times[-1]:.6f} s, reference {reference:.6f} s, ratio {out.times[-1] / reference:.5f}")
    assert out.times[-1] <= 1.01 * reference, (out.times[-1], reference)
    # 10x resampling of the timed motion: link angles, rates and accelerations between samples by
    # the path's joint-angle spline and a constant path acceleration per step, torques by Newton-Euler
    from scipy.interpolate import CubicSpline

    q = planner.joint_angles(out.path)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    s = s / s[-1]
    spline = CubicSpline(s, q)
    sd = np.linalg.norm(out.velocities, axis=1) / np.maximum(np.linalg.norm(spline(s, 1), axis=1), 1e-300)
    L = mech.linkage.lengths
    mass, com, inert = [x["mass"] for x in links], [x["com"] for x in links], [x["inertia"] for x in links]
    worst = 0.0
    for i in range(len(s) - 1):
        u = (sd[i + 1] ** 2 - sd[i] ** 2) / (2 * (s[i + 1] - s[i]))
        for f in np.arange(1, 10) / 10:
            si = s[i] + f * (s[i + 1] - s[i])
            x = max(sd[i] ** 2 + 2 * u * (si - s[i]), 0.0)
            qq, d1, d2 = spline(si), spline(si, 1), spline(si, 2)
            th = np.concatenate([[out.path[0, 0]], out.path[0, 0] + np.cumsum(qq[1:])])
            rates = np.concatenate([[0.0], np.cumsum(d1[1:])]) * np.sqrt(x)
            acc = np.concatenate([[0.0], np.cumsum(d1[1:] * u + d2[1:] * x)])
            t, _ = truth.newton_euler(L, th, rates, acc, mass, com, inert, [0.0, 0.0], [], np.zeros(4), [0])
            worst = max(worst, abs(t[0]) / limit)
    print(f"largest torque between samples at 10x: {worst:.6f} of the limit")
    assert worst <= 1.0, worst
