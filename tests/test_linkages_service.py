"""Linkages over HTTP (api.md, "Linkages"): the examples endpoint, plan and topology with joints and
links or pylinkage's JSON, the answers' shapes (validated by their response models), units, the
CSV columns by coordinate, and the 422s that name their field."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest
from pylinkage.mechanism import fourbar
from pylinkage.mechanism.serialization import mechanism_to_dict

from planner.linkages import linkage_example
from service.http.app import create_app
from service.settings import Settings
from tests.strict import StrictClient


@pytest.fixture(scope="module")
def client():
    with StrictClient(create_app(Settings(workers=1))) as c:
        yield c


def test_the_examples_endpoint_lists_the_named_linkages(client):
    r = client.get("/v1/mechanisms/examples")
    assert r.status_code == 200
    names = {e["name"] for e in r.json()["examples"]}
    assert {"slider-crank", "inverted-slider-crank", "watt-i", "watt-ii", "stephenson-iii", "jansen", "klann",
            "two-cylinder-arm"} <= names
    for example in r.json()["examples"]:  # each plans as it is listed: its inputs driven a little from the drawing
        m = example["mechanism"]
        at = {j["name"]: np.array(j["at"]) for j in m["joints"]}
        goal = {}
        for inp in m["inputs"]:
            if "crank" in inp:
                goal[inp["name"]] = 10.0
            else:
                a, b = inp["actuator"]
                goal[inp["name"]] = 1.02 * float(np.hypot(*(at[b] - at[a])))
        got = client.post("/v1/plan", json={"mechanism": m, "units": "deg", "goal": {"joints": goal}})
        assert got.status_code in (200, 422), got.text
        if got.status_code == 422:
            assert "dead point" in got.json()["detail"][0]["msg"]
        else:
            assert got.json()["exists"] is True


def test_plan_through_a_dead_point_lists_it(client):
    d = linkage_example("stephenson-iii")
    r = client.post("/v1/plan", json={"mechanism": d, "units": "deg", "include": ["positions"],
                                      "goal": {"inputs": {"crank": 100}, "signs": {"D": 1}}})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["exists"] is True
    assert out["coordinates"][0] == "crank" and "output.angle" in out["coordinates"]
    assert len(out["positions"]) == len(out["path"])
    [dead] = out["dead_points"]
    assert dead["joint"] == "D" and dead["links"] == ["link5", "output"]
    assert np.isclose(dead["value"], -2.714, atol=1e-3)  # degrees
    assert np.isclose(out["path"][-1][0] % 360, 100)


def test_different_circuits_are_no_with_the_certificate(client):
    r = client.post("/v1/plan", json={"mechanism": linkage_example("watt-ii"),
                                      "goal": {"inputs": {"crank": 1.0}, "signs": {"D": -1}}})
    assert r.status_code == 200
    out = r.json()
    assert out["exists"] is False and out["path"] is None
    assert out["certificate"]["kind"] == "circuits"
    assert out["certificate"]["start"] != out["certificate"]["goal"]


def test_topology_reports_circuits_dead_points_and_configurations(client):
    r = client.post("/v1/topology", json={"mechanism": linkage_example("stephenson-iii"), "units": "deg",
                                          "configurations": [{"inputs": {"crank": 100}, "signs": {"D": 1}},
                                                             {"inputs": {"crank": -60}, "signs": "start"}]})
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["mobility"] == 1 and out["inputs"] == ["crank"]
    drawn = [c for c in out["circuits"] if c["drawn"]]
    assert len(drawn) == 1 and drawn[0]["full_turn"] == {"crank": False}
    assert [p["joint"] for p in drawn[0]["dead_points"]] == ["D", "D"]
    assert out["configurations"][0]["circuit"] == drawn[0]["id"]
    assert out["configurations"][1]["valid"] is False
    assert out["certificate"]["kind"] == "interval"


def test_pylinkage_json_is_taken_as_it_is(client):
    mech = fourbar(1.0, 3.0, 3.0, 4.0, omega=0.05, initial_angle=0.3)
    data = mechanism_to_dict(mech)
    r = client.post("/v1/plan", json={"mechanism": {"pylinkage": data}, "goal": {"joints": {"crank": 2.0}}})
    assert r.status_code == 200, r.text
    assert r.json()["exists"] is True
    assert np.isclose(r.json()["path"][-1][0], 2.0)


def test_the_csv_export_names_the_coordinates(client):
    r = client.post("/v1/plan?format=csv", json={"mechanism": linkage_example("slider-crank"), "units": "deg",
                                                 "goal": {"joints": {"crank": 120}}})
    assert r.status_code == 200, r.text
    rows = list(csv.reader(io.StringIO(r.text)))
    assert rows[0] == ["s", "crank [deg]", "crank.angle [deg]", "rod.angle [deg]", "B.s"]
    table = np.array(rows[1:], dtype=float)
    assert np.isclose(table[-1, 1], 120) and table[0, 0] == 0 and np.all(np.diff(table[:, 0]) > 0)


@pytest.mark.parametrize("body, field, match", [
    ({"mechanism": {"foo": 1}, "goal": {"joints": {"crank": 1}}}, "mechanism", "gives `pivots`"),
    ({"goal": {"joints": {"crank": 1}}}, "mechanism.links[1].joints", "unknown joint 'Q'"),
    ({"goal": {"joints": {"nope": 1}}}, "goal.joints", "names input 'nope'"),
    ({"goal": {"joints": {"crank": 1}}, "obstacles": [{"point": [0, 0]}]}, "obstacles", "meets obstacle '#0' at sample 0"),
    ({"goal": {"joints": {"crank": 1}}, "obstacles": [], "actuated": [1]}, "actuated", "does not apply to a linkage"),
])
def test_bad_linkage_bodies_are_422_naming_the_field(client, body, field, match):
    if "mechanism" not in body:
        d = linkage_example("four-bar")
        if body["goal"]["joints"].get("crank") == 1 and "obstacles" not in body:
            d["links"][1]["joints"] = ["A", "Q"]
        body = {"mechanism": d, **body}
    r = client.post("/v1/plan", json=body)
    assert r.status_code == 422, r.text
    detail = r.json()["detail"][0]
    assert match in detail["msg"]
    assert ".".join(str(x) for x in detail["loc"][1:]).replace(".[", "[") .startswith(field.split("[")[0])


def test_a_plot_of_a_linkage_says_it_is_not_available_yet(client):
    body = {"mechanism": linkage_example("four-bar"), "goal": {"joints": {"crank": 1.0}}}
    r = client.post("/v1/plot", json=body)
    assert r.status_code == 422, r.text
    assert "not available yet" in r.json()["detail"][0]["msg"]
