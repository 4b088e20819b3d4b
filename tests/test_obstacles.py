"""Obstacles and the certified clearance (obstacles.md sections 1-3), against oracles computed
another way: link distances by shapely, winding numbers by signed ray crossings
(`tests/truth.py`), and every certified path re-checked by shapely at 10x resampling."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import planner
from planner.obstacles import link_clearance
from planner.random import random_problem
from tests import truth


def _specs(rng: np.random.Generator, centre: np.ndarray, size: float, count: int) -> list[dict]:
    """`count` random obstacles (points, discs, convex polygons from random points) around `centre`."""
    out: list[dict] = []
    for k in range(count):
        c = centre + rng.uniform(-size, size, 2)
        kind = k % 3
        if kind == 0:
            out.append({"point": c.tolist(), "name": f"p{k}"})
        elif kind == 1:
            out.append({"disc": {"center": c.tolist(), "radius": float(rng.uniform(0.01, 0.2) * size)}, "name": f"d{k}"})
        else:
            out.append({"polygon": (c + rng.uniform(-0.2, 0.2, (6, 2)) * size).tolist(), "name": f"g{k}"})
    return out


def _planned(n: int, rng: np.random.Generator, max_step: float = 0.05):
    p = random_problem(n, "connected", rng)
    path = planner.plan(p.lengths, p.start, p.goal, max_step=max_step).path
    joints = planner.Linkage(p.lengths).joint_positions(path).reshape(-1, 2)
    return p, path, joints.mean(axis=0), float(np.ptp(joints, axis=0).max())


def test_link_distances_are_shapelys(rng):
    for n in (4, 6, 11):
        p, path, centre, size = _planned(n, rng)
        specs = _specs(rng, centre, size, 7)
        obstacles = planner.Obstacles.of(specs)
        rows = path[:: max(1, path.shape[0] // 12)]
        dist, which = link_clearance(planner.Linkage(p.lengths), rows, obstacles)
        for k, theta in enumerate(rows):
            exact = truth.link_distances(p.lengths, theta, specs)
            np.testing.assert_allclose(dist[k], exact.min(axis=1), atol=1e-12 * size)
            assert np.allclose(exact[np.arange(n), which[k]], exact.min(axis=1), atol=1e-12 * size)


def test_a_link_through_a_polygon_or_touching_a_disc_is_at_distance_zero():
    linkage = planner.Linkage([2.0, 1.0, 2.0, 1.0])  # a parallelogram: link 2 from (2, 1) to (0, 1)
    theta = np.array([0.0, np.pi / 2, np.pi, 3 * np.pi / 2])
    obstacles = planner.Obstacles.of([
        {"polygon": [[0.9, 0.8], [1.1, 0.8], [1.1, 1.2], [0.9, 1.2]], "name": "crossed"},  # link 2 passes through
        {"disc": {"center": [2.5, 0.5], "radius": 0.5}, "name": "touching"},  # touches link 1 (x = 2)
    ])
    dist, _ = link_clearance(linkage, theta, obstacles)
    assert dist[0, 2] == 0.0 and dist[0, 1] == pytest.approx(0.0, abs=1e-15)


def test_winding_numbers_are_the_signed_crossings(rng):
    for n in (5, 8):
        p, path, centre, size = _planned(n, rng)
        specs = _specs(rng, centre, 0.5 * size, 9)
        obstacles = planner.Obstacles.of(specs)
        linkage = planner.Linkage(p.lengths)
        rows = path[:: max(1, path.shape[0] // 10)]
        got = planner.winding_numbers(linkage, rows, obstacles)
        for k, theta in enumerate(rows):
            polygon = truth.joints(p.lengths, theta)[:-1]
            for j, o in enumerate(obstacles.items):
                assert got[k, j] == truth.winding_number(polygon, tuple(o.anchor)), (k, j)
        assert planner.winding_numbers(linkage, rows[0], obstacles).shape == (len(specs),)


def test_a_loop_around_a_point_winds_once():
    square = planner.Linkage([1.0, 1.0, 1.0, 1.0])
    theta = np.array([0.0, np.pi / 2, np.pi, 3 * np.pi / 2])  # counter-clockwise unit square
    obstacles = planner.Obstacles.of([{"point": [0.5, 0.5]}, {"point": [1.5, 0.5]}])
    assert planner.winding_numbers(square, theta, obstacles).tolist() == [1, 0]
    assert planner.winding_numbers(square, -theta, obstacles).tolist() == [0, 0]  # mirrored below the base


@pytest.mark.parametrize("specs, kwargs, message", [
    ([{"disc": {"center": [0, 0], "radius": -1}}], {}, r"`obstacles\[0\].disc.radius` is -1: a radius must be finite and >= 0"),
    ([{"polygon": [[0, 0], [1, 1], [2, 2]]}], {}, r"`obstacles\[0\].polygon` is degenerate: its 3 vertices span no area"),
    ([{"polygon": [[0, 0], [1, 0]]}], {}, r"`obstacles\[0\].polygon` is degenerate"),
    ([{"point": [0, 0]}, {"box": [0, 0]}], {}, r"`obstacles\[1\]` must be one of \{\"point\"\}, \{\"disc\"\} or \{\"polygon\"\}"),
    ([{"point": [0, 0], "disc": {"center": [0, 0], "radius": 1}}], {}, r"`obstacles\[0\]` must be one of"),
    ([{"point": [0, float("nan")]}], {}, r"`obstacles\[0\].point` must be a finite point"),
    ([{"disc": {"center": [0, 0]}}], {}, r"`obstacles\[0\].disc` must be \{\"center\": \[x, y\], \"radius\": r\}"),
    ([{"point": [0, 0], "name": "a"}, {"point": [1, 0], "name": "a"}], {}, r"repeat the name 'a'"),
    ([], {"clearance": -0.1}, r"`clearance` is -0.1: it must be finite and >= 0"),
    ([], {"link_width": float("inf")}, r"`link_width` is inf: it must be finite and >= 0"),
])
def test_malformed_obstacles_are_refused_at_the_field(specs, kwargs, message):
    with pytest.raises(planner.ObstacleError, match=message):
        planner.Obstacles.of(specs, **kwargs)


def test_a_polygon_is_its_convex_hull_counter_clockwise():
    o = planner.Obstacles.of([{"polygon": [[1, 1], [0, 0], [1, 0], [0, 1], [0.5, 0.5], [0.5, 0]]}]).items[0]
    area = 0.5 * np.sum(o.vertices[:, 0] * np.roll(o.vertices[:, 1], -1) - np.roll(o.vertices[:, 0], -1) * o.vertices[:, 1])
    assert o.vertices.shape == (4, 2) and area == pytest.approx(1.0)


@pytest.mark.parametrize("exact_up_to", [0, 1 << 14])
def test_the_certified_clearance_holds_at_10x_resampling(rng, monkeypatch, exact_up_to):
    from planner.obstacles import clearance

    monkeypatch.setattr(clearance, "EXACT_UP_TO", exact_up_to)
    certified = 0
    for trial in range(12):
        p, path, centre, size = _planned(6 + trial % 3, rng)
        specs = _specs(rng, centre, size, 5)
        try:
            c = planner.check_clearance(p.lengths, path, specs, clearance=0.01 * size)
        except planner.CollisionError as exc:
            assert exc.distance == exc.distance and exc.obstacle in {s["name"] for s in specs}
            continue
        except planner.ObstacleError as exc:
            assert "the base (link 0)" in str(exc)
            continue
        certified += 1
        assert c.path.shape[0] == path.shape[0] + c.added and c.min >= 0
        truth.check_path(p.lengths, p.start, p.goal, c.path, 0.05)
        rows = truth.resampled(p.lengths, c.path)
        exact = np.array([truth.link_distances(p.lengths, theta, specs)[1:].min() for theta in rows])
        assert exact.min() - 0.01 * size >= c.min - 1e-12 * size
    assert certified >= 3


def test_a_collision_at_a_sample_names_sample_link_and_obstacle(rng):
    p, path, _, _ = _planned(6, rng)
    joints = planner.Linkage(p.lengths).joint_positions(path)
    k = path.shape[0] // 2
    spot = joints[k, 3]  # joint 3 at sample k: links 2 and 3 touch a disc about it (distance 0)
    pin = {"disc": {"center": spot.tolist(), "radius": 1e-9 * p.lengths.sum()}, "name": "pin"}  # not a point: rounding
    with pytest.raises(planner.CollisionError, match=r"the path collides: link \d comes within .* of obstacle 'pin'") as info:
        planner.check_clearance(p.lengths, path, [pin])
    assert info.value.obstacle == "pin" and info.value.distance <= 0 and info.value.sample <= k


def test_a_collision_between_samples_is_found_by_splitting(rng):
    p, path, _, _ = _planned(6, rng, max_step=0.2)
    linkage = planner.Linkage(p.lengths)
    k = path.shape[0] // 2
    between = planner.project_closure(p.lengths, 0.5 * (path[k] + path[k + 1]))
    joints = linkage.joint_positions(np.stack([path[k], between, path[k + 1]]))
    spot = 0.5 * (joints[1, 3] + joints[1, 4])  # link 3's middle halfway between samples k and k + 1
    spec = [{"point": spot.tolist(), "name": "pin"}]
    assert truth.link_distances(p.lengths, path[k], spec)[1:].min() > 0
    assert truth.link_distances(p.lengths, path[k + 1], spec)[1:].min() > 0
    with pytest.raises(planner.CollisionError, match="between samples") as info:
        planner.check_clearance(p.lengths, path, spec, 0.2)
    assert info.value.obstacle == "pin" and info.value.sample == k  # the input's own sample numbers


def test_a_step_too_close_to_tell_is_split_and_certified():
    # a four-bar whose coupler passes 0.02 below a pin while one step moves the links by about 0.1
    lengths = np.array([2.0, 1.0, 2.0, 1.0])
    angles = np.linspace(np.pi / 2 - 0.3, np.pi / 2 + 0.3, 7)  # a parallelogram's crank swing
    path = np.stack([np.zeros_like(angles), angles, np.full_like(angles, np.pi), angles + np.pi], axis=1)
    top = planner.Linkage(lengths).joint_positions(path)[:, 2:4, 1].max()
    spec = [{"point": [1.0, float(top) + 0.02], "name": "pin"}]
    c = planner.check_clearance(lengths, path, spec, 0.1)
    assert c.added > 0 and c.obstacle == "pin" and 0 <= c.min <= 0.02
    rows = truth.resampled(lengths, c.path)
    assert min(truth.link_distances(lengths, theta, spec)[1:].min() for theta in rows) >= c.min - 1e-12


def test_the_base_within_the_margin_is_refused(six_bars):
    p = six_bars["connected"]
    path = planner.plan(p.lengths, p.start, p.goal).path
    base_mid = [0.5 * p.lengths[0] * np.cos(p.start[0]), 0.5 * p.lengths[0] * np.sin(p.start[0]) + 0.01]
    with pytest.raises(planner.ObstacleError, match=r"the base \(link 0\) is within 0.01 of obstacle 'frame'"):
        planner.check_clearance(p.lengths, path, [{"point": base_mid, "name": "frame"}], clearance=0.02)
    with pytest.raises(planner.ObstacleError, match="not also here"):
        planner.check_clearance(p.lengths, path, planner.Obstacles.of([]), clearance=0.1)


def test_no_obstacles_is_clear_everywhere(six_bars):
    p = six_bars["connected"]
    path = planner.plan(p.lengths, p.start, p.goal).path
    c = planner.check_clearance(p.lengths, path, [])
    assert c.min == float("inf") and c.added == 0 and np.array_equal(c.path, path)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(4, 9), count=st.integers(1, 6))
def test_property_a_certified_path_is_clear_when_resampled(seed, n, count):
    rng = np.random.default_rng(seed)
    p, path, centre, size = _planned(n, rng, max_step=0.1)
    specs = _specs(rng, centre, size, count)
    try:
        c = planner.check_clearance(p.lengths, path, specs, 0.1)
    except (planner.CollisionError, planner.ObstacleError):
        return
    rows = truth.resampled(p.lengths, c.path)
    exact = min(truth.link_distances(p.lengths, theta, specs)[1:].min() for theta in rows)
    assert exact >= c.min - 1e-12 * size


@pytest.mark.parametrize("n, per_entry", [(9, False), (9, True), (300, False), (300, True)])
def test_a_capped_distance_is_exact_below_the_cap_and_a_lower_bound_above(rng, n, per_entry):
    # 300 links: most links are bounded a chunk of links at a time, the rest one by one
    p, path, centre, size = _planned(n, rng)
    obstacles = planner.Obstacles.of(_specs(rng, centre, size, 6))
    linkage = planner.Linkage(p.lengths)
    exact, which = link_clearance(linkage, path, obstacles)
    cap = rng.uniform(0, 2 * np.median(exact), exact.shape) if per_entry else float(np.median(exact))
    capped, capped_which = link_clearance(linkage, path, obstacles, cap)
    cap = np.broadcast_to(cap, exact.shape)
    below = exact < cap
    assert below.any() and (~below).any()
    np.testing.assert_array_equal(capped[below], exact[below])
    assert np.array_equal(capped_which[below], which[below])
    assert (capped[~below] >= cap[~below]).all() and (capped[~below] <= exact[~below]).all()


@pytest.mark.parametrize("exact_up_to", [0, 1 << 14])
def test_a_check_in_many_blocks_of_steps_is_the_check_in_one(rng, monkeypatch, exact_up_to):
    # blocks of a few steps each, certified on the pool's threads, against one block: each step
    # is certified (or not) on its own, so both certify the same paths, with the same samples
    # added, the same minimum and places; where one fails so does the other
    from planner import _blocks
    from planner.obstacles import clearance

    monkeypatch.setattr(clearance, "EXACT_UP_TO", exact_up_to)
    compared = collided = 0
    for trial in range(10):
        p, path, centre, size = _planned(8 + trial % 4, rng, max_step=0.1)
        specs = _specs(rng, centre, 0.8 * size, 4)
        answers = []
        for steps_block, parallel_from in ((1 << 19, 1 << 20), (48 * path.shape[1], 1)):
            monkeypatch.setattr(clearance, "STEPS_BLOCK", steps_block)
            monkeypatch.setattr(_blocks, "PARALLEL_FROM", parallel_from)
            try:
                answers.append(planner.check_clearance(p.lengths, path, specs, 0.1))
            except planner.PathError as exc:
                answers.append(exc)
        one, many = answers
        if isinstance(one, Exception):
            assert isinstance(one, planner.CollisionError) and isinstance(many, planner.CollisionError)
            collided += 1
            continue
        assert not isinstance(many, Exception)
        compared += 1
        assert (many.min, many.sample, many.link, many.obstacle, many.added) == (one.min, one.sample, one.link,
                                                                               one.obstacle, one.added)
        np.testing.assert_array_equal(many.path, one.path)
        np.testing.assert_array_equal(many.kept, one.kept)
        np.testing.assert_array_equal(many.path[many.kept], path)
    assert compared >= 3 and collided >= 1


def test_max_samples_bounds_the_samples_every_block_adds_together(rng, monkeypatch):
    from planner.obstacles import clearance

    monkeypatch.setattr(clearance, "STEPS_BLOCK", 48 * 6)  # blocks of 8 steps
    lengths = np.array([2.0, 1.0, 2.0, 1.0])
    angles = np.linspace(np.pi / 2 - 0.3, np.pi / 2 + 0.3, 61)  # the crank swing below a pin, as above
    path = np.stack([np.zeros_like(angles), angles, np.full_like(angles, np.pi), angles + np.pi], axis=1)
    top = planner.Linkage(lengths).joint_positions(path)[:, 2:4, 1].max()
    spec = [{"point": [1.0, float(top) + 0.001], "name": "pin"}]
    added = planner.check_clearance(lengths, path, spec, 0.1).added
    assert added > 8, added
    assert planner.check_clearance(lengths, path, spec, 0.1, max_samples=61 + added).added == added
    with pytest.raises(planner.WorkLimitError, match=f"needs more than max_samples = {60 + added} samples"):
        planner.check_clearance(lengths, path, spec, 0.1, max_samples=60 + added)


@pytest.mark.parametrize("exact_up_to", [0, 1 << 14])  # 0: every distance capped first, as on large paths
def test_the_reported_minimum_is_the_least_exact_bound(rng, monkeypatch, exact_up_to):
    from planner.obstacles import clearance

    monkeypatch.setattr(clearance, "EXACT_UP_TO", exact_up_to)
    for trial in range(6):
        p, path, centre, size = _planned(7 + trial, rng)
        specs = _specs(rng, centre + 0.6 * size, 0.5 * size, 4)  # mostly beside the linkage: many distances capped
        try:
            c = planner.check_clearance(p.lengths, path, specs)
        except (planner.CollisionError, planner.ObstacleError):
            continue
        exact, _ = link_clearance(planner.Linkage(p.lengths), c.path, planner.Obstacles.of(specs))
        moved = np.abs(np.diff(c.path, axis=0)) * p.lengths  # the travel bound, summed either way round
        travel = np.minimum(np.cumsum(moved, axis=1), np.cumsum(moved[:, ::-1], axis=1)[:, ::-1])[:, 1:]
        least = (np.minimum(exact[:-1, 1:], exact[1:, 1:]) - 0.5 * travel).min()
        assert c.min == pytest.approx(least, abs=1e-15)
