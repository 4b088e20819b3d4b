"""A linkage's clearance among obstacles (api.md "Linkages"): the links' distances at a sample
against shapely's (segments, and plates as polygons), the certificate between samples against a
motion sampled 25 times finer, a contact that only happens between coarse samples, and the
answers over HTTP (the clearance, and the 422 naming the contact)."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon

import refine
from planner.linkages import linkage_example
from planner.linkages.clearance import check_linkage_clearance, link_clearances
from planner.linkages.problem import LinkageProblem
from planner.obstacles import CollisionError, Obstacles
from service.http.app import create_app
from service.settings import Settings
from tests.strict import StrictClient


def _shape(problem: LinkageProblem, link: str, X: np.ndarray):
    """The link at joint positions `X` `(J, 2)` as shapely sees it: a segment, or a plate's polygon."""
    L = problem.linkage
    pts = [X[L.index(j)] for j in L.fixed(L.link(link))]
    return LineString(pts) if len(pts) == 2 else Polygon(pts).convex_hull


def _shapely_obstacle(spec: dict):
    if "point" in spec:
        return Point(spec["point"])
    if "disc" in spec:
        return Point(spec["disc"]["center"]).buffer(spec["disc"]["radius"], 256)
    return Polygon(spec["polygon"])


@pytest.mark.parametrize("name", ["four-bar", "stephenson-iii", "jansen", "slider-crank"])
def test_the_links_distances_are_shapelys(name, rng):
    problem = LinkageProblem.of({"mechanism": linkage_example(name)})
    c = problem.construction
    u = problem.drawn.u + rng.uniform(-0.4, 0.4, (6, 1))
    X, D = c.positions(u)
    X = X[(D > 0).all(axis=1)]
    size = c.longest
    lo, hi = c.drawn_points.min(axis=0) - 0.3 * size, c.drawn_points.max(axis=0) + 0.3 * size
    specs = []
    for k in range(8):
        at = rng.uniform(lo, hi)
        kind = k % 3
        if kind == 0:
            specs.append({"name": f"o{k}", "point": at.tolist()})
        elif kind == 1:
            specs.append({"name": f"o{k}", "disc": {"center": at.tolist(), "radius": float(rng.uniform(0.05, 0.3) * size)}})
        else:
            r = rng.uniform(0.05, 0.3) * size
            t = np.sort(rng.uniform(0, 2 * np.pi, 5))
            specs.append({"name": f"o{k}", "polygon": (at + r * np.column_stack([np.cos(t), np.sin(t)])).tolist()})
    obstacles = Obstacles.of(specs)
    dist, which = link_clearances(c, X, obstacles)
    L = problem.linkage
    for k in range(X.shape[0]):
        for b, lk in enumerate(L.links):
            if all(L.joints[L.index(j)].ground for j in L.fixed(lk)):
                assert np.isinf(dist[k, b])
                continue
            shape = _shape(problem, lk.name, X[k, :len(L.joints)])
            truth = min(shape.distance(_shapely_obstacle(s)) for s in specs)
            assert dist[k, b] == pytest.approx(truth, abs=1e-4 * size), (name, lk.name)  # shapely's disc: 256 segments


def _crank_turn(obstacles: list[dict], max_step: float, clearance: float = 0.0):
    d = {"mechanism": linkage_example("four-bar"), "goal": {"joints": {"crank": 3.0}}, "obstacles": obstacles,
         "clearance": clearance}
    return LinkageProblem.of(d), d


def test_the_certified_clearance_is_a_lower_bound_of_a_motion_sampled_finer():
    obstacles = [{"name": "post", "disc": {"center": [2.0, 2.6], "radius": 0.25}},
                 {"name": "wall", "polygon": [[4.6, -2.0], [5.6, -2.0], [5.6, 1.0], [4.6, 1.0]]}]
    problem, _ = _crank_turn(obstacles, 0.05, clearance=0.02)
    res = problem.plan(0.05)
    cleared = res.clearance
    assert cleared is not None and cleared.min > 0
    fine = problem.plan(0.002)
    dist, _ = link_clearances(problem.construction, fine.points, problem.obstacles)
    truth = float((dist - 0.02).min())
    assert cleared.min <= truth + 1e-12
    assert cleared.min > truth - 0.1  # and not far below it: about half of a step's travel


def test_a_contact_between_coarse_samples_is_found():
    problem = LinkageProblem.of({"mechanism": linkage_example("four-bar")})
    c = problem.construction
    u0 = problem.drawn.u
    U = np.array([[u0], [u0 + 0.8]])  # one coarse step of the crank
    X, _ = c.positions(U)
    signs = np.broadcast_to(c.drawn_signs, (2, len(c.signed)))
    mid, _ = c.positions(np.array([[u0 + 0.4]]))
    O2, A = mid[0, problem.linkage.index("O2")], mid[0, problem.linkage.index("A")]
    obstacle = Obstacles.of([{"name": "pin", "point": (0.5 * (O2 + A)).tolist()}])  # on the crank, halfway through
    dist, _ = link_clearances(c, X, obstacle)
    assert (dist > 0).all() and (dist[:, 0] > 0.2).all()  # clear at both samples, the crank by far
    with pytest.raises(CollisionError, match="obstacle 'pin' .*link 'crank'") as info:
        check_linkage_clearance(c, U, signs, X, obstacle, lambda u: f"crank = {u[0]:.4f}")
    assert info.value.obstacle == "pin" and info.value.link == 0


@pytest.fixture(scope="module")
def client():
    with StrictClient(create_app(Settings(workers=1))) as c:
        yield c


def test_a_linkage_plan_among_obstacles_carries_its_clearance(client):
    body = {"mechanism": linkage_example("four-bar"), "goal": {"joints": {"crank": 3.0}},
            "obstacles": [{"name": "post", "disc": {"center": [2.0, 2.6], "radius": 0.25}}], "clearance": 0.02}
    r = client.post("/v1/plan", json=body)
    assert r.status_code == 200, r.text
    c = r.json()["clearance"]
    assert c["obstacle"] == "post" and c["link"] in ("coupler", "crank", "rocker") and c["min"] > 0
    r = client.post("/v1/refine", json={**body, "limits": {"velocity": 1.0, "acceleration": 2.0}})
    assert r.status_code == 200, r.text
    assert r.json()["clearance"] == c  # one input: the refined motion is the plan's


def test_a_linkage_plan_that_meets_an_obstacle_is_422_naming_the_contact(client):
    body = {"mechanism": linkage_example("four-bar"), "goal": {"joints": {"crank": 3.0}},
            "obstacles": [{"name": "pin", "point": [1.3, 0.3]}], "clearance": 0.05}
    r = client.post("/v1/plan", json=body)
    assert r.status_code == 422, r.text
    detail = r.json()["detail"][0]
    assert detail["loc"][-1] == "obstacles"
    assert "obstacle 'pin'" in detail["msg"] and "link 'coupler'" in detail["msg"] and "crank = " in detail["msg"]


def test_a_smoothed_two_input_motion_is_certified_clear(client):
    m = linkage_example("two-cylinder-arm")
    drawn = LinkageProblem.of({"mechanism": m}).drawn
    body = {"mechanism": m, "goal": {"joints": {"boom_cylinder": drawn.values[0] + 0.2,
                                                "stick_cylinder": drawn.values[1] - 0.1}},
            "obstacles": [{"name": "rock", "disc": {"center": [1.0, 2.5], "radius": 0.3}}],
            "limits": {"velocity": {"boom_cylinder": 0.1, "stick_cylinder": 0.1}, "acceleration": 0.5}}
    r = client.post("/v1/refine", json=body)
    assert r.status_code == 200, r.text
    out = r.json()
    assert "smoothed over" in out["message"] and out["clearance"]["obstacle"] == "rock" and out["clearance"]["min"] > 0
    problem = LinkageProblem.of({"mechanism": m, "goal": body["goal"], "obstacles": body["obstacles"]})
    res = problem.plan(0.05)
    limits, _ = problem.refine_limits(body["limits"])
    smoothed = refine.refine_linkage(problem.construction, res, limits, obstacles=problem.obstacles)
    fine_dist, _ = link_clearances(problem.construction, smoothed.points, problem.obstacles)
    assert smoothed.clearance.min <= fine_dist.min() + 1e-12
