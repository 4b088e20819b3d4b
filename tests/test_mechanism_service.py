"""The designer's description over HTTP (api.md, "Mechanisms"): pivots, names, units, start and
goal forms, a crank driven to an angle, the series and reports, joint limits, per-joint timing
limits and the exports, checked against pylinkage's positions, a real ROS JointTrajectory
(rosbags) and the Python API's answer for the same description."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

import planner
from service.http.app import create_app
from service.settings import Settings
from tests.strict import StrictClient
from tests.test_mechanism import FIRST_DEG, STEP_DEG, STEPS, _pylinkage
from tests.truth import check_path


@pytest.fixture(scope="module")
def client():
    with StrictClient(create_app(Settings(workers=1))) as c:
        yield c


@pytest.fixture(scope="module")
def crank_rocker():
    """pylinkage's crank-rocker and nbar's mechanism body for it (pivots O1, O2, B, A)."""
    sim = _pylinkage(2.0)
    f = sim[0]
    mechanism = {"pivots": [f[0].tolist(), f[1].tolist(), f[3].tolist(), f[2].tolist()],
                 "joint_names": ["crank", "O2", "B", "A"],
                 "coupler_points": [{"name": "mid", "link": 2, "along": 0.5, "normal": 0.0}]}
    return sim, mechanism


def _crank_goal_deg(crank_deg: float) -> float:
    """Joint `crank` (between link 3, A -> O1, and the ground) is pi - the crank's direction."""
    return 180.0 - crank_deg


def test_a_driven_crank_in_degrees_reproduces_pylinkage_over_http(client, crank_rocker):
    sim, mechanism = crank_rocker
    last = FIRST_DEG + STEP_DEG * STEPS
    body = {"mechanism": mechanism, "units": "deg", "goal": {"joints": {"crank": _crank_goal_deg(last)}},
            "include": ["link_angles", "joint_angles", "pivots", "coupler_points"]}
    r = client.post("/v1/plan", json=body)
    assert r.status_code == 200, r.text[:300]
    out = r.json()
    assert out["exists"] and out["moves"][0]["kind"] == "driven" and out["units"] == "deg"
    assert out["joint_names"] == ["crank", "O2", "B", "A"]
    path = np.radians(out["path"])
    lengths = planner.Mechanism.from_pivots(mechanism["pivots"]).linkage.lengths
    check_path(lengths, path[0], path[-1], path, planner.DEFAULT_MAX_STEP)
    joints = np.array(out["joint_angles"])
    assert np.allclose(joints, np.degrees(planner.Mechanism.from_pivots(mechanism["pivots"]).joint_angles(path)))
    assert np.all(np.diff(joints[:, 0]) < 0)  # the crank joint moves monotonically (the crank turns forward)
    pivots = np.array(out["pivots"])
    assert pivots.shape == (path.shape[0], 4, 2)
    crank = np.unwrap(np.radians(180.0 - joints[:, 0]))
    targets = np.radians(FIRST_DEG + STEP_DEG * np.arange(1, STEPS + 1))
    targets += 2 * np.pi * np.round((crank[0] - targets[0]) / (2 * np.pi))
    from scipy.interpolate import CubicSpline
    assert np.abs(CubicSpline(crank, pivots[:, 2])(targets) - sim[:, 3]).max() < 1e-6
    mid = np.array(out["coupler_points"]["mid"])
    assert np.allclose(mid, 0.5 * (pivots[:, 2] + pivots[:, 3]))
    four = out["report"]["four_bar"]
    assert four["input_joint"] == "crank" and 40 < four["transmission_angle_min"] < four["transmission_angle_max"] < 110
    assert out["limits"] == {"ok": True, "violations": []}
    # the same description through Python gives the same path
    mech = planner.Mechanism.from_pivots(mechanism["pivots"], mechanism["joint_names"])
    same = mech.plan_to_joints(mech.start, {0: np.radians(_crank_goal_deg(last))})
    assert np.allclose(same.path, path, atol=1e-12)


def test_start_and_goal_forms_give_the_same_goal(client, crank_rocker):
    _, mechanism = crank_rocker
    mech = planner.Mechanism.from_pivots(mechanism["pivots"])
    goal = mech.drive(mech.start, {0: mech.joint_angles(mech.start)[0] - 1.0})[-1]
    pivots = mech.pivots(goal)[0].tolist()
    forms = [goal.tolist(), {"link_angles": goal.tolist()}, {"joint_angles": mech.joint_angles(goal).tolist()},
             {"pivots": pivots}]
    ends = []
    for form in forms:
        r = client.post("/v1/plan", json={"mechanism": mechanism, "goal": form})
        assert r.status_code == 200, r.text[:300]
        ends.append(np.array(r.json()["path"][-1]))
    for end in ends[1:]:
        assert np.allclose(planner.wrap(end - ends[0]), 0.0, atol=1e-9)


def test_csv_and_npy_columns_carry_names_and_units(client, crank_rocker):
    _, mechanism = crank_rocker
    body = {"mechanism": mechanism, "units": "deg", "goal": {"joints": {"crank": 90.0}},
            "include": ["joint_angles", "coupler_points"], "limits": {"velocity": {"crank": 30.0}, "acceleration": 60.0},
            "knots": 30}
    r = client.post("/v1/refine?format=csv", json=body)
    assert r.status_code == 200, r.text[:300]
    rows = list(csv.reader(io.StringIO(r.text)))
    assert rows[0] == ["t [s]", "crank [deg]", "O2 [deg]", "B [deg]", "A [deg]", "mid.x", "mid.y"]
    table = np.array(rows[1:], dtype=float)
    npy = np.load(io.BytesIO(client.post("/v1/refine?format=npy", json=body).content))
    assert npy.shape == table.shape and np.allclose(npy, table)
    # the crank's velocity limit (30 deg/s) is kept, and nothing else is limited
    jt = client.post("/v1/refine?format=joint_trajectory&joints=crank", json=body).json()
    vel = np.array([p["velocities"] for p in jt["points"]])
    assert jt["joint_names"] == ["crank"] and np.abs(vel).max() <= 30.0 * (1 + 1e-6)
    assert np.abs(vel).max() >= 29.0  # time-optimal: the limit is reached


def test_the_joint_trajectory_loads_into_a_ros_message(client, crank_rocker):
    _, mechanism = crank_rocker
    body = {"mechanism": mechanism, "goal": {"joints": {"crank": 1.0}}, "limits": {"velocity": 1.0, "acceleration": 2.0},
            "knots": 30}
    jt = client.post("/v1/refine?format=joint_trajectory&joints=crank,B", json=body).json()
    store = get_typestore(Stores.ROS2_HUMBLE)
    types = store.types
    msg = types["trajectory_msgs/msg/JointTrajectory"](
        header=types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""),
        joint_names=jt["joint_names"],
        points=[types["trajectory_msgs/msg/JointTrajectoryPoint"](
            positions=np.array(p["positions"]), velocities=np.array(p["velocities"]),
            accelerations=np.array(p["accelerations"]), effort=np.array([], dtype=float),
            time_from_start=types["builtin_interfaces/msg/Duration"](**p["time_from_start"])) for p in jt["points"]])
    back = store.deserialize_cdr(store.serialize_cdr(msg, msg.__msgtype__), msg.__msgtype__)
    assert back.joint_names == ["crank", "B"] and len(back.points) == len(jt["points"])
    assert np.allclose(back.points[-1].positions, jt["points"][-1]["positions"])
    times = [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in back.points]
    assert np.all(np.diff(times) >= 0) and times[-1] > 0


def test_motor_csv_is_time_value_lines_of_one_joint(client, crank_rocker):
    _, mechanism = crank_rocker
    body = {"mechanism": mechanism, "units": "deg", "goal": {"joints": {"crank": 100.0}},
            "limits": {"velocity": 60.0, "acceleration": 120.0}, "knots": 30}
    r = client.post("/v1/refine?format=motor_csv&joint=crank", json=body)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    table = np.loadtxt(io.StringIO(r.text), delimiter=",")
    assert table.shape[1] == 2 and table[0, 0] == 0.0 and np.isclose(table[-1, 1], 100.0, atol=1e-6)
    r = client.post("/v1/refine?format=motor_csv", json=body)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "joint"]
    r = client.post("/v1/refine?format=motor_csv&joint=Z", json=body)
    assert r.status_code == 422 and "no joint 'Z': joints are crank, O2, B, A" in r.json()["detail"][0]["msg"]


def test_joint_limits_are_reported_and_kept_by_refine(client, crank_rocker):
    _, mechanism = crank_rocker
    mech = planner.Mechanism.from_pivots(mechanism["pivots"])
    q0 = mech.joint_angles(mech.start)
    limited = {**mechanism, "joint_limits": [None, None, [q0[2] - 0.3, q0[2] + 0.05], None]}
    body = {"mechanism": limited, "goal": {"joints": {"crank": float(q0[0] - 1.5)}}}
    out = client.post("/v1/plan", json=body).json()
    assert out["exists"] and not out["limits"]["ok"]
    first = out["limits"]["violations"][0]
    assert first["joint"] == "B" and first["limit"] in (q0[2] - 0.3, q0[2] + 0.05)
    refined = client.post("/v1/refine", json={**body, "knots": 30}).json()
    assert refined["status"] == "fallback" and "the input path already leaves the joint limits (joint B" in refined["message"]
    # limits the driven motion keeps: refine returns a path that keeps them too
    wide = {**mechanism, "joint_limits": [None, None, [-3.0, 3.0], None]}
    kept = client.post("/v1/refine", json={"mechanism": wide, "goal": body["goal"], "knots": 30}).json()
    assert kept["status"] in ("optimal", "acceptable") and kept["limits"]["ok"] and "keeps the joint limits" in kept["message"]


@pytest.mark.parametrize("body, loc, message", [
    ({"mechanism": {"pivots": [[0, 0], [0, 0], [1, 1]]}, "goal": [0, 0, 0]}, ["body", "mechanism", "pivots"],
     "pivots 0 and 1 coincide"),
    ({"mechanism": {"pivots": [[0, 0], [3, 0], [3.5, 1.9], [0.87, 0.5]], "joint_names": ["a", "b", "c", "d"]},
      "goal": {"joints": {"b": 0.0, "c": 0.0}}}, ["body", "goal", "joints"], "no closed configuration has joints b, c"),
    ({"mechanism": {"pivots": [[0, 0], [3, 0], [3.5, 1.9], [0.87, 0.5]]}, "goal": {"joints": {"Q": 0.0}}},
     ["body", "joints"], "no joint 'Q'"),
    ({"lengths": [1, 1, 1, 1], "mechanism": {"pivots": [[0, 0], [1, 0], [1, 1], [0, 1]]}, "goal": [0, 0, 0, 0]},
     ["body"], "give exactly one of `lengths` and `mechanism`"),
])
def test_bad_descriptions_are_422_at_the_field(client, body, loc, message):
    r = client.post("/v1/plan", json=body)
    assert r.status_code == 422
    detail = r.json()["detail"][0]
    assert detail["loc"][:len(loc)] == loc and message in detail["msg"], detail


def test_topology_and_plot_take_a_mechanism(client, crank_rocker):
    _, mechanism = crank_rocker
    mech = planner.Mechanism.from_pivots(mechanism["pivots"])
    r = client.post("/v1/topology", json={"mechanism": mechanism, "units": "deg",
                                          "configurations": [np.degrees(mech.start).tolist(), {"pivots": mechanism["pivots"]}]})
    assert r.status_code == 200, r.text[:300]
    out = r.json()
    assert out["kind"] == "two_components" and out["joint_names"] == ["crank", "O2", "B", "A"]
    assert [c["valid"] for c in out["configurations"]] == [True, True]
    assert out["configurations"][0]["component"] == out["configurations"][1]["component"] != 0
    r = client.post("/v1/plot?format=png", json={"mechanism": mechanism, "goal": {"joints": {"crank": 1.0}}})
    assert r.status_code == 200 and r.content.startswith(b"\x89PNG")
