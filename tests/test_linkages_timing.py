"""Velocity analysis and timing of linkages (linkages.md section 5, api.md "Linkages"): the points'
rates against the constraint Jacobian's null vector (`tests.linkage_truth.Bodies`, no dyads) and
against central differences of the exact positions; the path in its own length through a dead
point; TOPP-RA's timing against a fine-grid reference computed from exact samples alone; corners of
a two-input path; and refine of a linkage over HTTP with its exports and its 422s."""

from __future__ import annotations

import csv
import io
import re

import numpy as np
import pytest

import refine
from planner.errors import PathError
from planner.linkages import linkage_example
from planner.linkages.arclength import path_rates
from planner.linkages.problem import LinkageProblem
from planner.linkages.rates import coordinate_rates, point_rates
from planner.linkages.sampling import coordinates, unit_scale
from service.http.app import create_app
from service.settings import Settings
from tests.linkage_truth import Bodies, check_linkage_path
from tests.strict import StrictClient

ONE_INPUT = ["slider-crank", "inverted-slider-crank", "four-bar", "watt-i", "watt-ii", "stephenson-iii", "jansen", "klann"]


def rocker_driven() -> dict:
    """The example four-bar driven by its rocker: a dead point where crank and coupler line up."""
    m = linkage_example("four-bar")
    m["inputs"] = [{"name": "rocker", "crank": "rocker", "at": "O4"}]
    return m


def _feasible_inputs(problem: LinkageProblem, rng: np.random.Generator, count: int) -> np.ndarray:
    """Input values `(count, 1)` near the drawing where the drawn assembly exists and no step is near flat."""
    c = problem.construction
    span = 1.0 if problem.linkage.inputs[0].kind == "crank" else 0.2 * c.longest
    u = problem.drawn.u + rng.uniform(-span, span, size=(8 * count, 1))
    X, D = c.positions(u)
    ok = (D > 1e-3 * c.longest ** 4).all(axis=1) & (np.abs(c.orientations(X)) > 1e-3).all(axis=1)
    assert ok.sum() >= count
    return u[ok][:count]


@pytest.mark.parametrize("name", ONE_INPUT)
def test_point_rates_are_the_jacobian_null_vector_and_the_central_differences(name, rng):
    d = linkage_example(name)
    problem = LinkageProblem.of({"mechanism": d})
    c = problem.construction
    u = _feasible_inputs(problem, rng, 5)
    X, dX, ddX = point_rates(c, u, np.ones_like(u), c.drawn_signs)
    h = 1e-4 * (1.0 if problem.linkage.inputs[0].kind == "crank" else c.longest)
    Xp, _ = c.positions(u + h)
    Xm, _ = c.positions(u - h)
    size = c.longest
    assert np.abs(dX - (Xp - Xm) / (2 * h)).max() < 1e-6 * size / h * h + 1e-6 * size
    assert np.abs(ddX - (Xp - 2 * X + Xm) / h ** 2).max() < 1e-4 * size
    bodies = Bodies(d)
    J = len(problem.linkage.joints)
    for k in range(u.shape[0]):
        positions = {j.name: X[k, i] for i, j in enumerate(problem.linkage.joints)}
        try:
            q = bodies.poses_of(positions)
        except ValueError:  # a slot link fixed at one joint has no pose from positions alone
            break
        assert np.abs(bodies.residual(q)).max() < 1e-9 * size
        t = np.linalg.svd(bodies.jacobian(q))[2][-1]
        eps = 1e-6
        rate = (bodies.input_value(q + eps * t) - bodies.input_value(q - eps * t)) / (2 * eps)
        truth = {}
        for name_j, j in bodies.joints.items():
            b = next(b for b, f in enumerate(bodies.fixed) if name_j in f)
            truth[name_j] = bodies._dworld(q, b, np.asarray(j["at"], float)) @ t / rate
        want = np.array([truth[j.name] for j in problem.linkage.joints])
        assert np.abs(dX[k, :J] - want).max() < 1e-6 * max(1.0, np.abs(want).max()), name


def test_coordinate_rates_are_the_derivatives_of_the_coordinates(rng):
    for name in ("slider-crank", "inverted-slider-crank", "watt-ii"):
        problem = LinkageProblem.of({"mechanism": linkage_example(name)})
        c = problem.construction
        u = _feasible_inputs(problem, rng, 4)
        X, dX, ddX = point_rates(c, u, np.ones_like(u), c.drawn_signs)
        dQ, ddQ = coordinate_rates(c, np.ones_like(u), X, dX, ddX)
        h = 1e-4 * (1.0 if problem.linkage.inputs[0].kind == "crank" else c.longest)
        Q = [coordinates(c, v, c.positions(v)[0]) for v in (u - h, u, u + h)]
        fd1 = np.angle(np.exp(1j * (Q[2] - Q[0]))) / (2 * h)
        fd2 = np.angle(np.exp(1j * (Q[2] - Q[1]))) - np.angle(np.exp(1j * (Q[1] - Q[0])))
        assert np.abs(dQ - fd1).max() < 1e-6 * max(1, np.abs(dQ).max()), name
        assert np.abs(ddQ - fd2 / h ** 2).max() < 1e-4 * max(1, np.abs(ddQ).max()), name


def _plan(mechanism: dict, goal: dict, max_step: float = 0.05):
    problem = LinkageProblem.of({"mechanism": mechanism, "goal": goal})
    res = problem.plan(max_step)
    assert res.exists and res.path is not None
    return problem, res


def _through_dead_point(max_step: float = 0.05):
    m = rocker_driven()
    drawn = LinkageProblem.of({"mechanism": m}).drawn
    return _plan(m, {"inputs": {"rocker": drawn.u}, "signs": {"A": -drawn.signs[0]}}, max_step)


def test_the_path_in_its_length_is_smooth_through_a_dead_point():
    problem, res = _through_dead_point()
    [dead] = res.dead_points
    c = problem.construction
    r = path_rates(c, res.path[:, :1], res.signs, res.path, res.points)
    g = 1.0 / unit_scale(c)
    assert r.corners == ()
    assert np.allclose(np.sqrt(((r.dQ * g) ** 2).sum(axis=-1)), 1.0, atol=1e-9)  # unit speed in the metric
    i = dead["sample"]
    assert abs(r.dQ[0, i, 0]) < 1e-7  # the input stands still at its dead point while the links move
    assert np.abs(r.dQ[0, i, 1:]).max() > 0.1
    # the exact samples agree with the derivatives to third order in the step, both ways
    h = np.diff(r.s)[:, None]
    ahead = res.path[:-1] + h * r.dQ[1, :-1] + 0.5 * h * h * r.ddQ[1, :-1]
    back = res.path[1:] - h * r.dQ[0, 1:] + 0.5 * h * h * r.ddQ[0, 1:]
    assert (np.abs((ahead - res.path[1:]) * g).max(axis=1) / h[:, 0] ** 3).max() < 1.0
    assert (np.abs((back - res.path[:-1]) * g).max(axis=1) / h[:, 0] ** 3).max() < 1.0
    # the derivatives in the points agree with the coordinates': the input link turns at dQ's rate
    a, b = c.angle_points("rocker")
    v, dv = res.points[:, b] - res.points[:, a], r.dX[0, :, b] - r.dX[0, :, a]
    assert np.allclose((v[:, 0] * dv[:, 1] - v[:, 1] * dv[:, 0]) / (v ** 2).sum(axis=1), r.dQ[0, :, 0], atol=1e-9)


def _reference_time(problem: LinkageProblem, vmax: np.ndarray, amax: np.ndarray) -> float:
    """The least time under velocity and acceleration limits by toppra as its users call it, from
    exact samples only: a plan 20 times finer, a cubic spline through its coordinates in their chord
    length (no velocity analysis), toppra's own constraint classes on 2,000 gridpoints."""
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    res = problem.plan(0.0025)
    g = 1.0 / unit_scale(problem.construction)
    s = np.concatenate([[0.0], np.cumsum(np.sqrt(((np.diff(res.path, axis=0) * g) ** 2).sum(axis=1)))])
    path = toppra.SplineInterpolator(s, res.path)
    big = 1e6 * np.nanmax(np.where(np.isfinite(vmax), vmax, np.nan))
    v = np.where(np.isfinite(vmax), vmax, big)
    cons = [constraint.JointVelocityConstraint(np.stack([-v, v], axis=1)),
            constraint.JointAccelerationConstraint(np.stack([-amax, amax], axis=1))]
    instance = algo.TOPPRA(cons, path, gridpoints=np.linspace(0.0, s[-1], 2001))
    return float(instance.compute_trajectory(0.0, 0.0).duration)


@pytest.mark.parametrize("vmax_rocker, vmax_coupler, amax", [(0.5, 0.8, 2.0), (1.0, 1.0, 0.5)])
def test_timing_matches_a_fine_reference_and_keeps_the_limits(vmax_rocker, vmax_coupler, amax):
    problem, res = _through_dead_point(0.02)
    coords = problem.coordinates
    vmax = np.full(len(coords), np.inf)
    vmax[coords.index("rocker")], vmax[coords.index("coupler.angle")] = vmax_rocker, vmax_coupler
    amaxes = np.full(len(coords), amax)
    timed = refine.refine_linkage(problem.construction, res, (vmax, amaxes))
    assert timed.status == refine.Status.OPTIMAL and timed.metrics["timing"] == "toppra"
    assert "dead point" in timed.message
    t = timed.times
    assert t[0] == 0 and np.all(np.diff(t) > 0)
    assert np.all(np.abs(timed.velocities) <= vmax * (1 + 1e-6))
    assert np.all(np.abs(timed.accelerations) <= amaxes * (1 + 1e-6))
    assert np.allclose(timed.velocities[[0, -1]], 0.0, atol=1e-9)
    reference = _reference_time(problem, vmax, amaxes)
    assert abs(t[-1] - reference) < 0.01 * reference, (t[-1], reference)


def test_a_timed_motion_moves_as_its_velocities_say():
    problem, res = _through_dead_point(0.02)
    c = len(problem.coordinates)
    timed = refine.refine_linkage(problem.construction, res, (np.full(c, 1.0), np.full(c, 2.0)))
    # the trapezoid rule of the velocities gives each step (to its second-order error)
    step = 0.5 * (timed.velocities[1:] + timed.velocities[:-1]) * np.diff(timed.times)[:, None]
    assert np.abs(step - np.diff(res.path, axis=0)).max() < 1e-2 * np.abs(np.diff(res.path, axis=0)).max()


def test_without_limits_the_motion_has_unit_duration():
    problem, res = _through_dead_point()
    out = refine.refine_linkage(problem.construction, res, None)
    assert out.status == refine.Status.OPTIMAL and out.metrics["timing"] == "unit duration"
    assert out.times[0] == 0 and out.times[-1] == 1 and np.all(np.diff(out.times) > 0)


def _arm(goal_of) -> tuple[LinkageProblem, object]:
    m = linkage_example("two-cylinder-arm")
    drawn = LinkageProblem.of({"mechanism": m}).drawn
    return _plan(m, goal_of(drawn))


ARM_LIMITS = {"velocity": {"boom_cylinder": 0.1, "stick_cylinder": 0.1},
              "acceleration": {"boom_cylinder": 0.2, "stick_cylinder": 0.2}}


def _kink(problem: LinkageProblem, Q: np.ndarray) -> float:
    """The largest turn between consecutive steps, degrees (in the metric of the coordinates)."""
    d = np.diff(Q / unit_scale(problem.construction), axis=0)
    d = d / np.linalg.norm(d, axis=1)[:, None]
    return float(np.degrees(np.arccos(np.clip((d[1:] * d[:-1]).sum(axis=1), -1.0, 1.0))).max())


def test_a_two_input_path_is_smoothed_on_its_assembly_and_timed():
    problem, res = _arm(lambda drawn: {"inputs": {"boom_cylinder": drawn.values[0] + 0.25,
                                                  "stick_cylinder": drawn.values[1] - 0.12}, "signs": "start"})
    limits, _ = problem.refine_limits(ARM_LIMITS)
    out = refine.refine_linkage(problem.construction, res, limits, knots=48, max_step=0.05)
    assert out.status == refine.Status.OPTIMAL and "smoothed over 48 knots" in out.message
    assert _kink(problem, res.path) > 20 and _kink(problem, out.path) < 1  # the grid's corners are gone
    # the contract at every dense sample, checked from the description (closure) and the positions
    smoothed = type(res)(True, out.path, out.points, out.signs, res.circuit)
    check_linkage_path(problem, smoothed, 0.05)
    assert (problem.construction.signs_at(out.points)[0] == res.signs[0]).all()  # the planned assembly throughout
    assert np.allclose(out.path[[0, -1]], res.path[[0, -1]], atol=1e-12)
    assert out.metrics["corners"] == 0
    assert np.all(np.abs(out.velocities[:, :2]) <= 0.1 * (1 + 1e-6))
    assert np.allclose(out.velocities[[0, -1]], 0.0, atol=1e-9)


def test_a_two_input_path_through_a_dyad_flip_is_timed_as_planned_stopping_at_its_corners():
    problem, res = _arm(lambda drawn: {"inputs": {"boom_cylinder": drawn.values[0],
                                                  "stick_cylinder": drawn.values[1]},
                                       "signs": {"T": -drawn.signs[1]}})
    assert res.dead_points
    limits, _ = problem.refine_limits(ARM_LIMITS)
    out = refine.refine_linkage(problem.construction, res, limits)
    assert out.status == refine.Status.FALLBACK and "flips a dyad" in out.message
    rates = path_rates(problem.construction, res.path[:, :2], res.signs, res.path, res.points)
    assert out.metrics["corners"] == len(rates.corners) > 0
    assert np.allclose(out.velocities[list(rates.corners)], 0.0, atol=1e-9)  # at rest at each corner
    assert np.all(np.abs(out.velocities[:, :2]) <= 0.1 * (1 + 1e-6))


def test_the_excavator_arm_is_smoothed_over_three_inputs_closed_at_every_sample():
    m = linkage_example("excavator-arm")
    v = LinkageProblem.of({"mechanism": m}).drawn.values
    goal = {"joints": {"boom_cylinder": 1.2 * v[0], "stick_cylinder": 0.85 * v[1], "bucket_cylinder": 1.15 * v[2]}}
    problem, res = _plan(m, goal)
    cylinders = {"boom_cylinder": 0.1, "stick_cylinder": 0.1, "bucket_cylinder": 0.1}
    limits, _ = problem.refine_limits({"velocity": cylinders, "acceleration": 0.5})
    out = refine.refine_linkage(problem.construction, res, limits, knots=100, max_step=0.05)
    assert out.status in (refine.Status.OPTIMAL, refine.Status.ACCEPTABLE), out.message
    assert out.metrics["knots"] == 100 and out.metrics["timing"] == "toppra"
    check_linkage_path(problem, type(res)(True, out.path, out.points, out.signs, res.circuit), 0.05)
    assert (problem.construction.signs_at(out.points)[0] == res.signs[0]).all()
    assert np.allclose(out.path[-1, :3], [1.2 * v[0], 0.85 * v[1], 1.15 * v[2]], atol=1e-12)
    assert np.all(np.abs(out.velocities[:, :3]) <= 0.1 * (1 + 1e-6))


@pytest.fixture(scope="module")
def client():
    with StrictClient(create_app(Settings(workers=1))) as c:
        yield c


def _body(**extra) -> dict:
    m = rocker_driven()
    drawn = LinkageProblem.of({"mechanism": m}).drawn
    u = np.degrees(drawn.u) if extra.get("units") == "deg" else drawn.u
    return {"mechanism": m, "goal": {"inputs": {"rocker": u}, "signs": {"A": -drawn.signs[0]}},
            "limits": {"velocity": 1.0, "acceleration": 2.0}, **extra}


def test_refine_of_a_linkage_answers_its_timed_plan(client):
    r = client.post("/v1/refine", json=_body(units="deg", limits={"velocity": 60.0, "acceleration": 120.0}))
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["status"] == "optimal" and out["exists"] is True
    assert out["coordinates"] == ["rocker", "crank.angle", "coupler.angle", "rocker.angle"]
    assert len(out["times"]) == len(out["path"]) == len(out["velocities"]) == len(out["accelerations"])
    assert [p["joint"] for p in out["dead_points"]] == ["A"]
    assert np.abs(np.array(out["velocities"])).max() <= 60.0 * (1 + 1e-6)  # degrees per second, every angle


def test_a_linkage_refinement_exports_its_table_trajectory_and_motor(client):
    r = client.post("/v1/refine?format=csv", json=_body())
    assert r.status_code == 200, r.text
    rows = list(csv.reader(io.StringIO(r.text)))
    assert rows[0] == ["t", "rocker [rad]", "crank.angle [rad]", "coupler.angle [rad]", "rocker.angle [rad]"]
    t = np.array(rows[1:], dtype=float)[:, 0]
    assert t[0] == 0 and np.all(np.diff(t) > 0)
    r = client.post("/v1/refine?format=joint_trajectory", json=_body())
    assert r.status_code == 200, r.text
    traj = r.json()
    assert traj["joint_names"] == ["rocker", "O2", "O4", "A", "B"]
    first, last = traj["points"][0], traj["points"][-1]
    assert first["velocities"] == [0.0] * 5 and np.allclose(last["velocities"], 0.0, atol=1e-9)
    # joint A's angle is the coupler's less the crank's
    json_answer = client.post("/v1/refine", json=_body()).json()
    path = np.array(json_answer["path"])
    assert np.isclose(last["positions"][3], path[-1, 2] - path[-1, 1])
    r = client.post("/v1/refine?format=joint_trajectory&joints=B,rocker", json=_body())
    assert r.json()["joint_names"] == ["B", "rocker"]
    r = client.post("/v1/refine?format=motor_csv&joint=rocker", json=_body())
    assert r.status_code == 200
    table = np.array([line.split(",") for line in r.text.strip().splitlines()], dtype=float)
    assert np.allclose(table[:, 1], path[:, 0])


@pytest.mark.parametrize("query, extra, field, match", [
    ("", {"limits": {"velocity": {"nope": 1.0}, "acceleration": 1.0}}, "limits.velocity", "'nope', which is not a coordinate"),
    ("", {"limits": {"velocity": [1.0, 2.0], "acceleration": 1.0}}, "limits.velocity", "gives 2 limits, but the linkage has 4"),
    ("", {"limits": {"velocity": 1.0, "acceleration": 1.0, "torque": 2.0}}, "limits.torque", "need the mechanism's `inertia`"),
    ("", {"path": [[0.0, 0.0, 0.0]] * 2}, "path", "`path` of this linkage is K x 4 (K >= 2), one row per sample of its "
                                               "coordinates ['rocker', 'crank.angle', 'coupler.angle', 'rocker.angle']"),
    ("", {"path": [[0.0, 0.0, 0.0, 0.0]] * 2}, "path", "`path[0]` is no assembly of the linkage: no branch of its assembly holds"),
    ("?format=motor_csv&joint=rocker&value=torque", {}, "query.value", "needs the torque or force of input 'rocker'"),
    ("?format=motor_csv", {}, "query.joint", "exports one joint"),
    ("?format=joint_trajectory&joints=Z", {}, "query.joints", "names ['Z']"),
])
def test_bad_linkage_refinements_are_422_naming_the_field(client, query, extra, field, match):
    r = client.post(f"/v1/refine{query}", json=_body(**extra))
    assert r.status_code == 422, r.text
    detail = r.json()["detail"][0]
    assert match in detail["msg"]
    assert ".".join(str(x) for x in detail["loc"] if x != "body").startswith(field)


def test_a_linkage_refinement_with_two_inputs_is_smoothed(client):
    m = linkage_example("two-cylinder-arm")
    drawn = LinkageProblem.of({"mechanism": m}).drawn
    body = {"mechanism": m, "goal": {"joints": {"boom_cylinder": drawn.values[0] + 0.2,
                                                "stick_cylinder": drawn.values[1] - 0.1}},
            "limits": {"velocity": {"boom_cylinder": 0.1, "stick_cylinder": 0.1}, "acceleration": 0.5}}
    r = client.post("/v1/refine", json=body)
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["status"] in ("optimal", "acceptable") and "smoothed over" in out["message"], out["message"]
    assert np.isclose(out["path"][-1][0], drawn.values[0] + 0.2)
    assert len(out["path"]) == len(out["times"]) > out["stats"]["samples"]  # the smoothed motion's dense samples


@pytest.mark.parametrize("name, factors", [("two-cylinder-arm", [1.2, 0.9]), ("excavator-arm", [1.2, 0.85, 1.15])])
def test_the_smoothing_finds_the_optimum_of_the_natural_coordinate_problem(name, factors):
    """The shipped transcription (the inputs at the knots, the joints by the constructions) and
    the reference one (every point a variable, every step's equations as rows, handed to Ipopt
    without nbar's structure) reach the same knots where no margin is active."""
    import time

    from refine import natural_smooth, smooth_inputs

    m = linkage_example(name)
    p0 = LinkageProblem.of({"mechanism": m})
    names = [i.name for i in p0.linkage.inputs]
    problem, res = _plan(m, {"joints": dict(zip(names, (np.array(p0.drawn.values) * factors).tolist()))})
    a = len(names)
    ours = smooth_inputs(problem.construction, res.path[:, :a], res.path, res.signs[0], 32, 0.05, time.perf_counter() + 60)
    assert ours.ok
    knots, status, _, _ = natural_smooth(problem.construction, res.path[:, :a], res.path, res.signs[0], 32)
    assert status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    scale = np.array([problem.construction.longest] * a)
    assert np.abs((knots - ours.knots) / scale).max() < 1e-6


# --- a path given by the user ------------------------------------------------------------------


def _stephenson_across_a_dead_point(client) -> tuple[dict, dict]:
    """The Stephenson III's plan from the middle of one arc to the middle of the other on its
    circuit (through one dead point), over HTTP: the request and its answer."""
    d = linkage_example("stephenson-iii")
    p = LinkageProblem.of({"mechanism": d})
    circuits = p.model.circuits
    first, second = next(circuits.arcs_of(c) for c in range(circuits.count) if len(circuits.arcs_of(c)) == 2)
    ends = [{"inputs": {"crank": 0.5 * (arc.lo + arc.hi)},
             "signs": {s.joint: int(v) for s, v in zip(p.construction.signed, arc.signs, strict=True)}} for arc in (first, second)]
    body = {"mechanism": d, "start": ends[0], "goal": ends[1], "max_step": 0.05}
    r = client.post("/v1/plan", json=body)
    assert r.status_code == 200 and len(r.json()["dead_points"]) == 1
    return body, r.json()


def test_a_given_path_through_a_dead_point_is_sampled_checked_and_timed_as_the_plan_is(client):
    body, plan = _stephenson_across_a_dead_point(client)
    limits = {"velocity": 2.0, "acceleration": 4.0}
    planned = client.post("/v1/refine", json={**body, "limits": limits}).json()
    path = plan["path"]
    dead = plan["dead_points"][0]["sample"]
    # every tenth sample and the dead point's: sampled again within max_step, exact, timed
    coarse = sorted({*range(0, len(path), 10), dead, len(path) - 1})
    r = client.post("/v1/refine", json={"mechanism": body["mechanism"], "path": [path[k] for k in coarse], "max_step": 0.05,
                                        "limits": limits})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["status"] == "optimal" and [p["joint"] for p in out["dead_points"]] == ["D"]
    assert out["stats"]["given"] == len(coarse) and len(out["path"]) > len(coarse)
    problem = LinkageProblem.of({"mechanism": body["mechanism"]})
    res = problem.given([path[k] for k in coarse], 0.05)
    check_linkage_path(problem, res, 0.05)  # closure and steps at every sample, the flip only at the dead point
    assert np.allclose(np.array(out["path"])[[0, -1]], np.array(path)[[0, -1]], atol=1e-9)
    assert abs(out["times"][-1] - planned["times"][-1]) <= 0.01 * planned["times"][-1]
    # the whole plan given back, with its start and goal: the same motion
    r = client.post("/v1/refine", json={**body, "path": path, "limits": limits})
    assert r.status_code == 200, r.text
    assert abs(r.json()["times"][-1] - planned["times"][-1]) <= 1e-3 * planned["times"][-1]


@pytest.mark.parametrize("edit, match", [
    ("drop the dead point", r"`path` changes its assembly between samples \d+ and \d+ \(joint 'D' \(links \['link5', "
                            r"'output'\]\) flips\) away from a dead point"),
    ("round the crank", r"`path` between samples 0 and 1: the input's step from [-0-9.]+ to [-0-9.]+ leaves the branch"),
    ("move a sample", r"`path\[1\]` is no assembly of the linkage: its coordinates are 0.001 .* from the nearest"),
    ("another goal", r"`path` ends away from the `goal` configuration given with it"),
    ("not finite", r"`path\[2\]` is not finite"),
])
def test_a_given_linkage_path_that_breaks_the_contract_is_422_naming_why(client, edit, match):
    body, plan = _stephenson_across_a_dead_point(client)
    path = [list(p) for p in plan["path"]]
    dead = plan["dead_points"][0]["sample"]
    extra = {}
    if edit == "drop the dead point":
        path = path[:dead] + path[dead + 1:]
    elif edit == "round the crank":  # the plan's second sample reached the long way round, through both dead points
        path = [path[0], [path[1][0] + 2 * np.pi, *path[1][1:]]]
    elif edit == "move a sample":
        path[1][1] += 1e-3
    elif edit == "another goal":
        extra = {"goal": body["start"]}
    else:
        path[2][1] = float("nan")
    payload = {"mechanism": body["mechanism"], "path": path, "max_step": 0.05, **extra}
    if edit == "not finite":
        with pytest.raises(PathError, match=match):
            LinkageProblem.of({"mechanism": body["mechanism"]}).given(path, 0.05)
        return
    r = client.post("/v1/refine", json=payload)
    assert r.status_code == 422, r.text
    detail = r.json()["detail"][0]
    assert detail["loc"][-1] == "path"
    assert re.search(match, detail["msg"]), detail["msg"]


def test_a_given_two_input_path_is_certified_leg_by_leg_and_smoothed(client):
    m = linkage_example("two-cylinder-arm")
    drawn = LinkageProblem.of({"mechanism": m}).drawn
    goal = {"joints": {"boom_cylinder": drawn.values[0] + 0.2, "stick_cylinder": drawn.values[1] - 0.1}}
    plan = client.post("/v1/plan", json={"mechanism": m, "goal": goal}).json()
    limits = {"velocity": {"boom_cylinder": 0.1, "stick_cylinder": 0.1}, "acceleration": 0.5}
    given = plan["path"][::4] + [plan["path"][-1]]
    r = client.post("/v1/refine", json={"mechanism": m, "path": given, "limits": limits})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["status"] in ("optimal", "acceptable") and "smoothed over" in out["message"], out["message"]
    assert np.allclose(out["path"][-1][:2], plan["path"][-1][:2], atol=1e-12)
    # a flip of the stick's dyad between two samples is refused: a given path keeps one assembly
    flip = LinkageProblem.of({"mechanism": m, "goal": {"inputs": {"boom_cylinder": drawn.values[0],
                                                                  "stick_cylinder": drawn.values[1]},
                                                       "signs": {"T": -drawn.signs[1]}}})
    res = flip.plan(0.05)
    assert res.dead_points
    r = client.post("/v1/refine", json={"mechanism": m, "path": res.path.tolist()})
    assert r.status_code == 422
    assert "with two or more inputs a given path must keep one assembly" in r.json()["detail"][0]["msg"]
