"""Planning among obstacles (obstacles.md sections 3 and 4), against oracles computed another
way: every returned path re-checked by `tests/truth.py` (closure, steps, ends) and by shapely at
10x resampling; every certified "no path" re-derived (winding numbers by signed ray crossings
about a point inside the obstacle, which neither polygon touches; components by the
Kapovich-Millson table); and the grid's completeness checked where the table says a path exists."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import planner
from planner.loop.sampling import Sampling
from planner.obstacles._grid import grid_search
from planner.obstacles._rrt import rrt_connect
from planner.random import blocking_obstacles, random_problem
from tests import truth


def _blocked(n: int, count: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(20):
        p = random_problem(n, "connected", rng)
        specs = blocking_obstacles(p, count, rng)
        if specs is not None:
            return p, specs
    raise AssertionError("no blocking obstacles drawn")


def _check_answer(p, specs, res, margin: float = 0.0, max_step: float = 0.05) -> None:
    """The answer's promises, by the oracles: a path is valid and clear at 10x resampling; "no
    path" has a certificate that holds; null says what was searched."""
    if res.exists:
        truth.check_path(p.lengths, p.start, p.goal, res.path, max_step)
        rows = truth.resampled(p.lengths, res.path)
        least = min(truth.link_distances(p.lengths, th, specs)[1:].min() for th in rows)
        assert least > margin
        assert res.clearance is not None and 0 <= res.clearance.min <= least - margin + 1e-9
        return
    assert res.path is None
    if res.exists is None:
        assert res.certificate is None and res.searched["guarantee"] in ("resolution", "none")
        return
    cert = res.certificate
    assert cert is not None, "no path without a certificate"
    if cert["kind"] == "component":
        assert not truth.truth_exists(p.lengths, p.start, p.goal)
        return
    spec = next(s for s in specs if planner.Obstacles.of([s]).items[0].name == cert["obstacle"] or s.get("name") == cert["obstacle"])
    shape, radius = truth.obstacle_shape(spec)
    inside = shape.representative_point() if radius == 0 else shape
    x = (inside.x, inside.y) if hasattr(inside, "x") else tuple(inside.coords[0])
    for theta, expected in ((p.start, cert["start"]), (p.goal, cert["goal"])):
        assert truth.link_distances(p.lengths, theta, [spec]).min() > margin  # the polygon misses the obstacle
        assert truth.winding_number(truth.joints(p.lengths, theta)[:-1], x) == expected
    assert cert["start"] != cert["goal"]


@pytest.mark.parametrize("n, count", [(4, 1), (5, 2), (6, 1), (6, 3), (6, 8), (7, 2)])
def test_every_answer_among_obstacles_keeps_its_promise(n, count):
    kinds = set()
    for seed in range(6):
        p, specs = _blocked(n, count, seed)
        res = planner.plan(p.lengths, p.start, p.goal, obstacles=specs, search_seconds=2.0)
        _check_answer(p, specs, res)
        kinds.add(None if res.exists is None else (res.moves[0].kind if res.exists else res.certificate["kind"]))
    assert kinds - {None}, "every answer was null"


def test_an_exhausted_default_grid_is_refined_and_finds_the_path_a_finer_grid_holds():
    p, specs = _blocked(5, 3, 20)
    sampling = Sampling(0.05, None)
    far = time.perf_counter() + 60
    assert grid_search(planner.Linkage(p.lengths), p.start, p.goal, planner.Obstacles.of(specs), sampling, 24, far).exhausted
    assert grid_search(planner.Linkage(p.lengths), p.start, p.goal, planner.Obstacles.of(specs), sampling, 48, far).path is not None
    given = planner.plan(p.lengths, p.start, p.goal, obstacles=specs, resolution=24, search_seconds=5.0)
    assert given.exists is None and given.searched["resolution"] == 24 and given.searched["guarantee"] == "resolution"
    assert "no path through a grid of 24 cells per free diagonal" in given.reason
    res = planner.plan(p.lengths, p.start, p.goal, obstacles=specs, search_seconds=5.0)  # the default grid, then finer
    _check_answer(p, specs, res)
    assert res.exists and (res.searched["method"] == "rrt_connect" or res.searched["resolution"] == 48)


def test_a_null_answer_names_the_finest_grid_it_exhausted_within_the_search_time():
    p, specs = _blocked(5, 3, 3)
    t = time.perf_counter()
    res = planner.plan(p.lengths, p.start, p.goal, obstacles=specs, search_seconds=1.5)
    wall = time.perf_counter() - t
    _check_answer(p, specs, res)
    searched = res.searched
    assert res.exists is None and searched["method"] == "grid" and searched["guarantee"] == "resolution"
    assert searched["resolution"] > 24 and searched["seconds"] <= 1.5 and wall <= 1.5 + 1.0
    finest = searched["resolution"]
    assert f"no path through a grid of {finest} cells per free diagonal" in res.reason and "nor the coarser 24" in res.reason


def test_long_chains_are_searched_by_rrt_connect_and_their_paths_certified():
    found = 0
    for seed in range(4):
        p, specs = _blocked(10, 3, seed)
        res = planner.plan(p.lengths, p.start, p.goal, obstacles=specs, search_seconds=3.0)
        _check_answer(p, specs, res)
        if res.exists and res.moves[0].kind == "rrt":
            found += 1
            assert res.searched["method"] == "rrt_connect"
    assert found


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10**6), n=st.integers(4, 6), count=st.integers(1, 6))
def test_property_a_no_path_always_has_a_certificate_that_holds(seed, n, count):
    p, specs = _blocked(n, count, seed)
    res = planner.plan(p.lengths, p.start, p.goal, obstacles=specs, search_seconds=2.0)
    _check_answer(p, specs, res)


def test_a_winding_certificate_names_the_obstacle_and_both_numbers(pinned):
    res = planner.plan(pinned["lengths"], pinned["start"], pinned["goal"], obstacles=pinned["obstacles"])
    w = truth.winding_number(truth.joints(pinned["lengths"], pinned["start"])[:-1], (1.0, 0.4))
    assert abs(w) == 1 and res.exists is False and res.path is None
    assert res.certificate == {"kind": "winding", "obstacle": "pin", "start": w, "goal": 0}
    assert f"winds {w} times about obstacle 'pin' at start and 0 times at goal" in res.reason


def test_different_components_are_a_component_certificate_among_obstacles_too(rng):
    for _ in range(50):
        p = random_problem(7, "three_long", rng)
        if not truth.truth_exists(p.lengths, p.start, p.goal):
            break
    far = [{"disc": {"center": [100.0, 100.0], "radius": 1.0}}]
    res = planner.plan(p.lengths, p.start, p.goal, obstacles=far)
    assert res.exists is False and res.certificate == {"kind": "component"} and "different components" in res.reason


@pytest.mark.parametrize("n", [4, 5, 6])
def test_the_grid_connects_whatever_the_table_says_is_connected(n):
    """With no obstacle in reach, the grid alone (no obstacle-free plan) finds a path exactly
    when the Kapovich-Millson table says one exists: its flips and steps cover the C-space."""
    far = planner.Obstacles.of([{"point": [1e3, 1e3]}])
    for family in ("connected", "three_long"):
        rng = np.random.default_rng(n)
        for _ in range(8):
            p = random_problem(n, family, rng)
            lk = planner.Linkage(p.lengths)
            found = grid_search(lk, p.start, p.goal, far, Sampling(0.05), None, time.perf_counter() + 30)
            assert (found.path is not None) == truth.truth_exists(p.lengths, p.start, p.goal)
            if found.path is not None:
                truth.check_path(p.lengths, p.start, p.goal, found.path, 0.05)


@pytest.mark.parametrize("n", [4, 6, 9, 20])
def test_rrt_connect_connects_whatever_the_table_says_is_connected(n):
    """With no obstacle in reach, RRT-Connect in reachable-distance space alone finds a path
    from start to goal whenever the Kapovich-Millson table says one exists (its straight lines
    and flips reach every sign vector), and never one between two components."""
    far = planner.Obstacles.of([{"point": [1e3, 1e3]}])
    for family in ("connected", "three_long"):
        rng = np.random.default_rng(100 + n)
        for _ in range(6):
            p = random_problem(n, family, rng)
            lk = planner.Linkage(p.lengths)
            exists = truth.truth_exists(p.lengths, p.start, p.goal)
            found = rrt_connect(lk, p.start, p.goal, far, Sampling(0.05), time.perf_counter() + (10 if exists else 0.3))
            assert (found.path is not None) == exists
            if found.path is not None:
                truth.check_path(p.lengths, p.start, p.goal, found.path, 0.05)
                assert found.cleared.min > 0 and found.nodes >= 2


def test_a_clear_obstacle_free_plan_is_answered_as_it_is(six_bars):
    p = six_bars["connected"]
    lengths, start, goal = p.lengths, p.start, p.goal
    free = planner.plan(lengths, start, goal)
    res = planner.plan(lengths, start, goal, obstacles=[{"point": [50.0, 50.0]}])
    assert res.exists and res.searched is None and res.certificate is None
    np.testing.assert_array_equal(res.path, free.path)
    assert [m.kind for m in res.moves] == [m.kind for m in free.moves]
    assert res.clearance.min > 0 and res.clearance.added == 0
    empty = planner.plan(lengths, start, goal, obstacles=[])
    assert empty.clearance.min == np.inf


def test_a_margin_is_kept_along_every_path():
    p, specs = _blocked(6, 3, 3)
    res = planner.plan(p.lengths, p.start, p.goal, obstacles=specs, clearance=0.002, link_width=0.001)
    if res.exists:
        _check_answer(p, specs, res, margin=0.003)


def test_a_start_or_goal_that_collides_is_refused_naming_link_obstacle_and_distance(six_bars):
    p = six_bars["connected"]
    lengths, start, goal = p.lengths, p.start, p.goal
    lk = planner.Linkage(lengths)
    joints = lk.joint_positions(start)
    on_link2 = (0.5 * (joints[2] + joints[3])).tolist()
    post = {"disc": {"center": on_link2, "radius": 1e-9 * float(lengths.sum())}, "name": "post"}  # a point: rounding's
    with pytest.raises(planner.ObstacleError, match=r"the start collides: link 2 is within 0 of obstacle 'post'"):
        planner.plan(lengths, start, goal, obstacles=[post])
    on_goal = (0.5 * (lk.joint_positions(goal)[3] + lk.joint_positions(goal)[4])).tolist()
    assert truth.link_distances(lengths, start, [{"point": on_goal}]).min() > 0
    with pytest.raises(planner.ObstacleError, match=r"the goal collides: link 3 is within 0 of obstacle 'wall'") as info:
        planner.plan(lengths, start, goal, obstacles=[{"disc": {"center": on_goal, "radius": 1e-3}, "name": "wall"}])
    assert info.value.field == "goal"
    with pytest.raises(planner.ObstacleError, match=r"the base \(link 0\) is within 0 of obstacle 'floor'"):
        planner.plan(lengths, start, goal, obstacles=[{"point": [0.5 * float(lengths[0]), 0.0], "name": "floor"}])


@pytest.mark.parametrize("kwargs, message", [
    ({"resolution": 1}, r"`resolution` must be an integer >= 2 \(grid cells per free diagonal\), got 1"),
    ({"resolution": 2.5}, r"`resolution` must be an integer >= 2"),
    ({"resolution": 400}, r"`resolution` 400 gives \d+ grid nodes for 6 links, more than 262144"),
    ({"search_seconds": 0}, r"`search_seconds` is 0: it must be finite and > 0"),
    ({"search_seconds": "soon"}, r"`search_seconds` must be a number, got 'soon'"),
])
def test_search_options_are_checked(kwargs, message):
    p, specs = _blocked(6, 3, 0)
    with pytest.raises(planner.OptionError, match=message):
        planner.plan(p.lengths, p.start, p.goal, obstacles=specs, **kwargs)


def test_a_search_that_runs_out_of_time_says_so_and_claims_nothing():
    for seed in range(12):
        p, specs = _blocked(6, 3, seed)
        res = planner.plan(p.lengths, p.start, p.goal, obstacles=specs, search_seconds=1e-6)
        if res.searched is not None:
            assert res.exists is None and res.searched["guarantee"] == "none" and "ran out of time" in res.reason
            return
    raise AssertionError("no problem needed the search")
