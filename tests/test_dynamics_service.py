"""The dynamics of a timed motion over HTTP (api.md, "Dynamics"): a crank-rocker with mass
properties, gravity and a load, refined under velocity, acceleration and torque limits; the
answer's torques and pivot forces checked against Newton-Euler (`tests/truth.py`) at its own
samples, and the torque limits at every sample."""

from __future__ import annotations

import numpy as np
import pytest

import planner
from service.http.app import create_app
from service.settings import Settings
from tests import truth
from tests.strict import StrictClient

PIVOTS = [[0.0, 0.0], [3.0, 0.0], [3.49, 1.94], [0.82, 0.57]]
NAMES = ["crank", "O2", "B", "A"]


@pytest.fixture(scope="module")
def client():
    with StrictClient(create_app(Settings(workers=1))) as c:
        yield c


def _body(torque=None):
    inertia = [{"mass": 0.0, "com": [0.5, 0.0], "inertia": 0.0}, {"mass": 1.2, "com": [0.5, 0.0], "inertia": 0.9},
               {"mass": 2.0, "com": [0.5, 0.1], "inertia": 1.6}, {"mass": 0.5, "com": [0.5, 0.0], "inertia": 0.04}]
    mechanism = {"pivots": PIVOTS, "joint_names": NAMES, "coupler_points": [{"name": "P", "link": 2, "along": 0.5, "normal": 0.4}],
                 "inertia": inertia, "gravity": [0.0, -9.81], "loads": [{"point": "P", "force": [0.0, -5.0]}],
                 "actuated": ["crank"]}
    limits = {"velocity": 90.0, "acceleration": 360.0}
    if torque is not None:
        limits["torque"] = torque
    return {"mechanism": mechanism, "units": "deg", "goal": {"joints": {"crank": -60}}, "limits": limits, "knots": 40,
            "include": ["link_angles", "reactions"]}


def _link_rates(joint_rates: np.ndarray) -> np.ndarray:
    out = np.zeros_like(joint_rates)
    out[:, 1:] = np.cumsum(joint_rates[:, 1:], axis=1)
    return out


def test_a_timed_refinement_carries_torques_and_pivot_forces_that_are_newton_eulers(client):
    out = client.post("/v1/refine", json=_body()).json()
    assert out["status"] in ("optimal", "acceptable") and out["times"][-1] > 0
    d = out["dynamics"]
    assert d["actuated"] == ["crank"] and not d["least_norm"] and not d["singular"]
    path = np.radians(out["path"])
    vel, acc = _link_rates(np.radians(out["velocities"])), _link_rates(np.radians(out["accelerations"]))
    lengths = planner.Mechanism.from_pivots(PIVOTS).linkage.lengths
    body = _body()["mechanism"]
    mass = [x["mass"] for x in body["inertia"]]
    com = [x["com"] for x in body["inertia"]]
    inertia = [x["inertia"] for x in body["inertia"]]
    for k in range(0, path.shape[0], max(1, path.shape[0] // 12)):
        tau, pins = truth.newton_euler(lengths, path[k], vel[k], acc[k], mass, com, inertia, body["gravity"],
                                       [(2, 0.5, 0.4, (0.0, -5.0))], np.zeros(4), [0])
        scale = max(1.0, float(np.abs(pins).max()))
        assert d["torques"][k][0] == pytest.approx(tau[0], abs=1e-9 * scale)
        np.testing.assert_allclose(d["reactions"][k], pins, atol=1e-9 * scale)
    motor = d["motors"][0]
    torques = np.array(d["torques"])[:, 0]
    assert motor["joint"] == "crank" and motor["peak_torque"] == pytest.approx(np.abs(torques).max())
    assert 0 < motor["rms_torque"] <= motor["peak_torque"]


def _inertial(torque=None) -> dict:
    """The body in a horizontal plane without loads: every torque is inertial, so any positive
    limit can be kept by going slower."""
    body = _body(torque)
    body["mechanism"].update(gravity=None, loads=[])
    body["limits"].update(velocity=360.0, acceleration=3600.0)
    return body


def test_torque_limits_slow_the_motion_and_hold_at_every_sample(client):
    free = client.post("/v1/refine", json=_inertial()).json()
    peak = free["dynamics"]["motors"][0]["peak_torque"]
    limit = 0.5 * peak
    limited = client.post("/v1/refine", json=_inertial({"crank": limit})).json()
    assert limited["metrics"]["timing"] == "topp_ra" and limited["metrics"]["torque_limited"]
    torques = np.abs(np.array(limited["dynamics"]["torques"])[:, 0])
    assert torques.max() <= limit * (1 + 1e-6)
    assert limited["times"][-1] >= free["times"][-1]
    active = limited["dynamics"]["active"]
    assert any(run["limit"] == "torque" and run["joint"] == "crank" for run in active), active
    for run in active:
        if run["limit"] == "torque":
            assert all(torques[k] >= 0.99 * limit for k in range(run["first"], run["last"] + 1))


@pytest.mark.parametrize("change, loc, message", [
    (lambda b: b["mechanism"].update(actuated=[]), ["body", "mechanism", "actuated"], "0 actuated joints cannot drive a chain of 4 links"),
    (lambda b: b["mechanism"]["inertia"][1].update(mass=-1), ["body", "mechanism", "inertia", 1, "mass"], "greater than or equal"),
    (lambda b: b["mechanism"].update(loads=[{"point": "Q", "force": [0, 1]}]), ["body", "mechanism", "loads", 0, "point"],
     "not a coupler point"),
    (lambda b: b["limits"].update(torque={"O2": 1.0}), ["body", "limits", "torque"], "has no motor"),
])
def test_bad_dynamics_are_422_at_the_field(client, change, loc, message):
    body = _body()
    change(body)
    r = client.post("/v1/refine", json=body)
    assert r.status_code == 422, r.text[:300]
    detail = r.json()["detail"][0]
    assert detail["loc"][:len(loc)] == loc and message in detail["msg"], detail


def test_the_motors_may_be_named_beside_the_mechanism_too(client):
    body = _body()
    body["actuated"] = body["mechanism"].pop("actuated")
    out = client.post("/v1/refine", json=body).json()
    assert out["dynamics"]["actuated"] == ["crank"]
    both = _body()
    both["actuated"] = ["crank"]
    r = client.post("/v1/refine", json=both)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "actuated"]


def test_the_torques_are_in_every_export(client):
    body = _body()
    body["include"] = ["link_angles", "torques"]
    out = client.post("/v1/refine", json=body).json()
    tau = np.array(out["dynamics"]["torques"])[:, 0]
    table = client.post("/v1/refine?format=csv", json=body).text.splitlines()
    assert table[0].split(",")[-1] == "tau_crank"
    np.testing.assert_allclose([float(line.split(",")[-1]) for line in table[1:]], tau, rtol=1e-12)
    motor = np.loadtxt(client.post("/v1/refine?format=motor_csv&joint=crank&value=torque", json=body).text.splitlines(),
                       delimiter=",")
    np.testing.assert_allclose(motor[:, 0], out["times"], rtol=1e-12)
    np.testing.assert_allclose(motor[:, 1], tau, rtol=1e-12)
    traj = client.post("/v1/refine?format=joint_trajectory", json=body).json()
    effort = np.array([p["effort"] for p in traj["points"]])
    np.testing.assert_allclose(effort[:, 0], tau, rtol=1e-12)
    assert np.all(effort[:, 1:] == 0.0)  # joints without a motor
    r = client.post("/v1/refine?format=motor_csv&joint=O2&value=torque", json=body)
    assert r.status_code == 422 and "needs the torque of joint 'O2'" in r.json()["detail"][0]["msg"]


def _without_times(answer: dict) -> dict:
    return {k: v for k, v in answer.items() if k != "metrics"}


def test_the_base_inertia_may_be_null_or_left_out_with_the_same_answer(client):
    given = client.post("/v1/refine", json=_body()).json()
    for base in ("null", "left out"):
        body = _body()
        body["mechanism"]["inertia"] = [None, *body["mechanism"]["inertia"][1:]] if base == "null" else \
            body["mechanism"]["inertia"][1:]
        r = client.post("/v1/refine", json=body)
        assert r.status_code == 200, r.text
        assert _without_times(r.json()) == _without_times(given)


def test_a_null_inertia_for_a_moving_link_or_a_wrong_count_is_a_422_at_the_field(client):
    body = _body()
    body["mechanism"]["inertia"][2] = None
    r = client.post("/v1/refine", json=body)
    assert r.status_code == 422 and "`mechanism.inertia[2]` must be" in str(r.json()["detail"])
    body = _body()
    body["mechanism"]["inertia"] = body["mechanism"]["inertia"][2:]
    r = client.post("/v1/refine", json=body)
    assert r.status_code == 422 and "`mechanism.inertia` has 2 entries for 4 links" in str(r.json()["detail"])


def test_a_torque_limit_that_cannot_hold_the_mechanism_still_is_a_422_naming_joint_angles_and_the_least_torque(client):
    # under gravity and a load, half the unlimited motion's peak torque is less than what holds the crank-rocker still
    peak = client.post("/v1/refine", json=_body()).json()["dynamics"]["motors"][0]["peak_torque"]
    r = client.post("/v1/refine", json=_body({"crank": 0.5 * peak}))
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert "limits" in str(detail) and "torque" in str(detail)
    text = str(detail)
    assert f"`limits.torque` of joint 'crank' is {0.5 * peak:.6g}, but holding the mechanism still against gravity" in text
    assert "crank = " in text and "O2 = " in text and "the least limit that holds it everywhere is" in text
    least = float(text.split("the least limit that holds it everywhere is ")[1].split("'")[0].split('"')[0])
    ok = client.post("/v1/refine", json=_body({"crank": least * 1.05}))
    assert ok.status_code == 200 and ok.json()["status"] in ("optimal", "acceptable")
    assert ok.json()["metrics"]["timing"] == "topp_ra"


def test_an_untimed_refinement_says_so_in_status_and_refuses_timed_exports(client):
    body = dict(_body(), time_limit_s=1e-3)  # no time left for TOPP-RA: unit-duration placeholder times
    out = client.post("/v1/refine", json=body).json()
    assert out["status"] == "untimed" and out["metrics"]["timing"] == "unit_duration_after_time_limit"
    assert out["metrics"]["smoothing"] in ("optimal", "acceptable", "fallback") and out["dynamics"] is None
    for query in ("format=joint_trajectory", "format=motor_csv&joint=crank", "format=csv", "format=npy"):
        r = client.post(f"/v1/refine?{query}", json=body)
        assert r.status_code == 422, query
        assert "this refinement is untimed" in str(r.json()["detail"]) and "query" in str(r.json()["detail"])
