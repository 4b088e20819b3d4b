"""Obstacles where users meet them: the refiner's clearance rows and the HTTP bodies and answers
(api.md, "Obstacles"), checked by outside oracles: shapely's distances at 10x resampling, the
winding numbers by signed ray crossings, and the same problem in the planner's and the pivots'
frames."""

from __future__ import annotations

import re

import numpy as np
import pytest

import planner
import refine
from planner.random import blocking_obstacles, random_problem
from service.http.app import create_app
from service.settings import Settings
from tests import truth
from tests.strict import StrictClient


@pytest.fixture(scope="module")
def client():
    with StrictClient(create_app(Settings(workers=1))) as c:
        yield c


def _searched(seed: int, n: int = 6, count: int = 3):
    """A problem whose obstacle-free plan collides and whose plan among obstacles has a path."""
    rng = np.random.default_rng(seed)
    for _ in range(40):
        p = random_problem(n, "connected", rng)
        specs = blocking_obstacles(p, count, rng)
        if specs is None:
            continue
        res = planner.plan(p.lengths, p.start, p.goal, obstacles=specs)
        if res.exists:
            return p, specs, res
    raise AssertionError("no problem with a path among obstacles")


def _windings(lengths, path, specs) -> np.ndarray:
    """`(K, m)` winding numbers of the joint polygon about a point of each obstacle (ray crossings)."""
    points = []
    for spec in specs:
        shape, _ = truth.obstacle_shape(spec)
        centre = shape.representative_point() if shape.geom_type == "Polygon" else shape
        points.append((centre.x, centre.y))
    return np.array([[truth.winding_number(truth.joints(lengths, th)[:-1], x) for x in points] for th in path])


@pytest.mark.parametrize("seed", [0, 1, 7])
def test_a_refined_path_is_clear_at_every_dense_sample_and_keeps_its_winding_numbers(seed):
    p, specs, planned = _searched(seed)
    out = refine.refine(p.lengths, planned.path, knots=100, obstacles=specs)
    truth.check_path(p.lengths, p.start, p.goal, out.path, 0.05)
    least = truth.least_distance(p.lengths, truth.resampled(p.lengths, out.path), specs)
    assert least > 0 and out.clearance is not None and 0 <= out.clearance.min <= least + 1e-9
    w = _windings(p.lengths, out.path[:: max(1, out.path.shape[0] // 40)], specs)
    assert (w == w[0]).all() and (w[0] == _windings(p.lengths, p.start[None], specs)[0]).all()
    if out.status != refine.Status.FALLBACK:
        assert "certified clear of the obstacles" in out.message


def test_clearance_rows_are_added_when_the_free_optimum_cuts_through_an_obstacle():
    """Seed 1's grid path hugs a disc: the margin-free optimum crosses it, so the solves after
    the first keep clearance rows, and the answer is still certified (not a fallback)."""
    p, specs, planned = _searched(1)
    out = refine.refine(p.lengths, planned.path, knots=100, obstacles=specs)
    assert out.metrics["solves"] >= 2 and "clearance rows" in out.metrics["solver"], out.metrics
    assert out.status != refine.Status.FALLBACK, out.message


def test_a_refinement_that_cannot_be_certified_falls_back_to_the_input(monkeypatch):
    from refine import _clearance

    p, specs, planned = _searched(1)
    monkeypatch.setattr(_clearance, "ACTIVE_SHARE", -1.0)  # no pair ever gets a row
    out = refine.refine(p.lengths, planned.path, knots=100, obstacles=specs)
    assert out.status == refine.Status.FALLBACK and "not certified clear of the obstacles" in out.message
    np.testing.assert_allclose(out.path, planned.path)
    assert truth.least_distance(p.lengths, truth.resampled(p.lengths, out.path), specs) > 0


def test_an_input_path_that_collides_is_refused(six_bars):
    p = six_bars["connected"]
    path = planner.plan(p.lengths, p.start, p.goal).path
    middle = planner.Linkage(p.lengths).joint_positions(path[path.shape[0] // 2])
    centre = (0.5 * (middle[2] + middle[3])).tolist()  # a disc, not a point exactly on the link: rounding's
    post = {"disc": {"center": centre, "radius": 1e-9 * float(p.lengths.sum())}, "name": "post"}
    with pytest.raises(refine.PathError, match=r"the input path is not clear of the obstacles: the path collides: "
                                               r"link [12] comes within 0 of obstacle 'post'"):  # link 1 lies along it there too
        refine.refine(p.lengths, path, obstacles=[post])


def test_plan_over_http_carries_the_certified_clearance_and_what_was_searched(client):
    p, specs, planned = _searched(0)
    body = {"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist(), "obstacles": specs}
    r = client.post("/v1/plan", json=body)
    assert r.status_code == 200, r.text[:300]
    out = r.json()
    assert out["exists"] is True and out["moves"][0]["kind"] in ("grid", "rrt") and out["certificate"] is None
    assert out["searched"]["method"] == {"grid": "grid", "rrt": "rrt_connect"}[out["moves"][0]["kind"]]
    path = np.array(out["path"])
    truth.check_path(p.lengths, p.start, p.goal, path, 0.05)
    least = truth.least_distance(p.lengths, truth.resampled(p.lengths, path), specs)
    assert 0 < out["clearance"]["min"] <= least + 1e-9
    assert out["clearance"]["obstacle"] in {s["name"] for s in specs} and 1 <= out["clearance"]["link"] < 6
    assert set(out["searched"]) >= {"seconds", "samples", "resolution", "guarantee"}
    assert out["report"]["clearance_min"] == out["clearance"]["min"]  # the designer's report shows it too


def test_a_winding_certificate_over_http(client, pinned):
    body = pinned
    out = client.post("/v1/plan", json=body).json()
    assert out["exists"] is False and out["path"] is None and out["searched"] is None
    assert out["certificate"]["kind"] == "winding" and out["certificate"]["obstacle"] == "pin"
    assert abs(out["certificate"]["start"]) == 1 and out["certificate"]["goal"] == 0
    assert "cannot change that number" in out["reason"]


def test_topology_reports_each_configurations_winding_numbers_and_clearance(client):
    p, specs, _ = _searched(0)
    body = {"lengths": p.lengths.tolist(), "configurations": [p.start.tolist(), p.goal.tolist()], "obstacles": specs}
    out = client.post("/v1/topology", json=body).json()
    for report, theta in zip(out["configurations"], (p.start, p.goal), strict=True):
        names = [s["name"] for s in specs]
        assert list(report["winding"]) == names
        assert [report["winding"][k] for k in names] == _windings(p.lengths, theta[None], specs)[0].tolist()
        assert report["clearance"] == pytest.approx(truth.link_distances(p.lengths, theta, specs).min(), abs=1e-12)


def test_refine_over_http_keeps_the_clearance(client):
    p, specs, _ = _searched(7)
    body = {"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist(), "obstacles": specs,
            "knots": 60, "limits": {"velocity": 1.0, "acceleration": 2.0}}
    out = client.post("/v1/refine", json=body).json()
    assert out["status"] in ("optimal", "acceptable", "fallback") and out["clearance"]["min"] >= 0
    path = np.array(out["path"])
    assert truth.least_distance(p.lengths, truth.resampled(p.lengths, path), specs) > 0


def test_obstacles_of_a_mechanism_are_in_the_pivots_frame(client):
    p, specs, _ = _searched(0)
    shift = np.array([10.0, -4.0])
    pivots = (shift + planner.Linkage(p.lengths).joint_positions(p.start)[:-1]).tolist()
    moved = []
    for s in specs:
        if "disc" in s:
            moved.append({"name": s["name"], "disc": {"center": (np.array(s["disc"]["center"]) + shift).tolist(),
                                                      "radius": s["disc"]["radius"]}})
        else:
            moved.append({"name": s["name"], "polygon": (np.array(s["polygon"]) + shift).tolist()})
    plain = client.post("/v1/plan", json={"lengths": p.lengths.tolist(), "start": p.start.tolist(),
                                          "goal": p.goal.tolist(), "obstacles": specs}).json()
    framed = client.post("/v1/plan", json={"mechanism": {"pivots": pivots}, "goal": p.goal.tolist(),
                                           "obstacles": moved}).json()
    assert framed["exists"] is True and framed["clearance"]["min"] == pytest.approx(plain["clearance"]["min"], rel=1e-9)
    np.testing.assert_allclose(planner.wrap(np.array(framed["path"]) - plain["path"]), 0.0, atol=1e-6)  # rounding of the pivots


@pytest.mark.parametrize("change, loc, message", [
    ({"obstacles": [{"disc": {"center": [0, 0], "radius": -1}}]}, ["body", "obstacles", 0, "disc", "radius"],
     "greater than or equal to 0"),
    ({"obstacles": [{"polygon": [[0, 0], [1, 1], [2, 2]]}]}, ["body", "obstacles", 0, "polygon"], "is degenerate"),
    ({"obstacles": [{"point": [0, 0], "disc": {"center": [0, 0], "radius": 1}}]}, ["body", "obstacles", 0],
     "exactly one of `point`, `disc` and `polygon`"),
    ({"obstacles": [{"point": [1, 1]}], "clearance": -0.1}, ["body", "clearance"], "greater than or equal to 0"),
    ({"search_seconds": 0}, ["body", "search_seconds"], "greater than 0"),
])
def test_bad_obstacles_are_422_at_the_field(client, change, loc, message):
    lengths = [1.0, 0.9, 0.8, 0.7, 0.6, 0.5]
    start = planner.random.random_configuration(lengths, np.random.default_rng(3)).tolist()
    goal = planner.random.random_configuration(lengths, np.random.default_rng(4), start[0]).tolist()
    r = client.post("/v1/plan", json={"lengths": lengths, "start": start, "goal": goal, **change})
    assert r.status_code == 422, r.text[:300]
    detail = r.json()["detail"][0]
    assert detail["loc"][:len(loc)] == loc and re.search(message, detail["msg"]), detail


def test_the_base_or_the_start_within_the_margin_is_a_422_naming_link_obstacle_and_distance(client):
    lengths = [1.0, 0.9, 0.8, 0.7, 0.6, 0.5]
    start = planner.random.random_configuration(lengths, np.random.default_rng(3), 0.3)
    goal = planner.random.random_configuration(lengths, np.random.default_rng(4), 0.3)
    body = {"lengths": lengths, "start": start.tolist(), "goal": goal.tolist()}
    floor = {"point": [0.5 * np.cos(0.3), 0.5 * np.sin(0.3)], "name": "floor"}  # on the base, which runs along 0.3 rad
    detail = client.post("/v1/plan", json=dict(body, obstacles=[floor])).json()["detail"][0]
    assert detail["loc"] == ["body", "obstacles"] and "the base (link 0) is within 0 of obstacle 'floor'" in detail["msg"]
    joints = planner.Linkage(lengths).joint_positions(start)
    near = {"disc": {"center": (0.5 * (joints[3] + joints[4])).tolist(), "radius": 0.01}, "name": "pin"}
    detail = client.post("/v1/plan", json=dict(body, obstacles=[near], clearance=0.05)).json()["detail"][0]
    assert detail["loc"] == ["body", "start"]
    assert re.search(r"the start collides: link 3 is within 0 of obstacle 'pin', less than the margin 0.05", detail["msg"])


def _four_bar():
    """A crank-rocker by pivots: O1 (0, 0), O2 (4, 0), B, A with the crank O1-A of length 1 at 90 degrees."""
    a = np.array([0.0, 1.0])
    o2 = np.array([4.0, 0.0])
    rocker, coupler = 3.0, 3.5
    d = np.linalg.norm(o2 - a)
    along = (coupler**2 - rocker**2 + d * d) / (2 * d)
    b = a + along * (o2 - a) / d + np.sqrt(coupler**2 - along**2) * np.array([-(o2 - a)[1], (o2 - a)[0]]) / d
    return {"pivots": [[0.0, 0.0], o2.tolist(), b.tolist(), a.tolist()], "joint_names": ["crank", "O2", "B", "A"]}


def test_a_driven_motion_into_an_obstacle_is_replanned_around_it(client):
    mechanism = _four_bar()
    post = [np.cos(np.radians(135.0)), np.sin(np.radians(135.0))]  # on the crank's circle, 45 degrees ahead
    body = {"mechanism": mechanism, "units": "deg", "goal": {"joints": {"crank": -180.0}},
            "obstacles": [{"point": post, "name": "post"}]}
    free = client.post("/v1/plan", json=dict(body, obstacles=None)).json()
    assert free["moves"][0]["kind"] == "driven"
    out = client.post("/v1/plan", json=body).json()
    assert out["exists"] is True and out["moves"][0]["kind"] != "driven", out["moves"]
    path = np.radians(out["path"])
    lengths = planner.Mechanism.from_pivots(mechanism["pivots"]).linkage.lengths
    assert truth.least_distance(lengths, truth.resampled(lengths, path), [{"point": post}]) > 0
    assert out["clearance"]["min"] > 0


def test_a_driven_motion_that_cannot_clear_an_obstacle_is_a_422_naming_the_contact(client):
    mechanism = _four_bar()
    posts = [{"point": [np.cos(np.radians(a)), np.sin(np.radians(a))], "name": f"post{a}"} for a in (135, 45)]
    body = {"mechanism": mechanism, "units": "deg", "goal": {"joints": {"crank": -180.0}}, "obstacles": posts}
    r = client.post("/v1/plan", json=body)
    assert r.status_code == 422, r.text[:300]
    detail = r.json()["detail"][0]
    assert detail["loc"] == ["body", "goal", "joints"]
    # the crank's tip A (links 2 and 3 meet there) reaches the post at crank direction 135 degrees,
    # joint angle 45 degrees (the joint is the base's direction less link 3's, A -> O1)
    found = re.search(r"driving joints crank hits obstacle 'post135' with link [23] at crank = (-?[0-9.]+) deg", detail["msg"])
    assert found and 40 < float(found.group(1)) < 50, detail["msg"]
    assert "no clear motion to that goal was found either" in detail["msg"]


def test_a_batch_among_obstacles_answers_each_item_with_its_guarantee(client, pinned):
    import orjson

    from tests.test_jobs import wait

    p, specs, _ = _searched(0)
    found = {"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist(), "obstacles": specs}
    broken = dict(found, obstacles=[{"disc": {"center": [0, 0], "radius": -1}}])
    items = [found, pinned, broken]
    job = client.post("/v1/jobs", json={"operation": "batch", "request": {"operation": "plan", "items": items}}).json()["id"]
    assert wait(client, job)["status"] == "done"
    lines = [orjson.loads(x) for x in client.get(f"/v1/jobs/{job}/result?format=ndjson").content.splitlines()]
    assert [line["index"] for line in lines] == [0, 1, 2]
    assert [line["status"] for line in lines] == [200, 200, 422]
    assert lines[0]["answer"]["exists"] is True and lines[0]["answer"]["clearance"]["min"] > 0
    assert lines[1]["answer"]["exists"] is False and lines[1]["answer"]["certificate"]["kind"] == "winding"
    assert lines[2]["error"]["detail"][0]["loc"] == ["body", "obstacles", 0, "disc", "radius"]
