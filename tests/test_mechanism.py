"""`planner.Mechanism` against an outside tool: pylinkage (PyPI) models the same crank-rocker
four-bar from the same pivots; nbar's driven motion must reproduce its coupler-pivot positions
at its crank angles, and its two assembly modes must be nbar's two components. Then the
designer's conversions (pivots, joint angles, coupler points, limits) against hand-computed
values, and the errors."""

from __future__ import annotations

import numpy as np
import pylinkage as pl
import pytest
from scipy.interpolate import CubicSpline

import planner
from planner.mechanism import (
    CouplerPoint,
    DriveError,
    Mechanism,
    MechanismError,
    four_bar_report,
    singularity_distance,
)
from planner.random import random_problem
from tests.truth import check_path

#: ground 3, crank 1, coupler 3, rocker 2: a Grashof crank-rocker (the crank turns fully)
GROUND, CRANK, COUPLER, ROCKER = 3.0, 1.0, 3.0, 2.0
STEP_DEG, STEPS, FIRST_DEG = 5.0, 60, 30.0


def _pylinkage(hint_y: float) -> np.ndarray:
    """pylinkage's simulation of the crank-rocker: `(STEPS, 4, 2)` positions of O1, O2, the
    crank tip A and the coupler-rocker pivot B at crank angles FIRST_DEG + STEP_DEG * (1..STEPS);
    `hint_y` picks the assembly (B above or below the ground line at the start)."""
    o1, o2 = pl.Ground(0.0, 0.0, name="O1"), pl.Ground(GROUND, 0.0, name="O2")
    crank = pl.Crank(anchor=o1, radius=CRANK, angular_velocity=np.radians(STEP_DEG), initial_angle=np.radians(FIRST_DEG),
                     name="A")
    b = pl.RRRDyad(anchor1=crank.output, anchor2=o2, distance1=COUPLER, distance2=ROCKER, x=2.5, y=hint_y, name="B")
    return np.array(list(pl.Linkage([o1, o2, crank, b]).step(iterations=STEPS)), dtype=float)


def _mechanism(frame: np.ndarray) -> Mechanism:
    """nbar's description from the same pivots, in loop order O1, O2, B, A: link 0 the ground,
    link 1 the rocker (O2 -> B), link 2 the coupler (B -> A), link 3 the crank (A -> O1); the crank
    is driven at joint 0 (between the crank and the ground), whose angle is pi - the crank angle."""
    return Mechanism.from_pivots([frame[0], frame[1], frame[3], frame[2]], joint_names=["crank", "O2", "B", "A"])


@pytest.mark.parametrize("hint_y", [2.0, -2.0])  # both assembly modes
def test_the_driven_crank_reproduces_pylinkage(hint_y):
    sim = _pylinkage(hint_y)
    mech = _mechanism(sim[0])
    assert np.allclose(mech.linkage.lengths, [GROUND, ROCKER, COUPLER, CRANK])
    last_deg = FIRST_DEG + STEP_DEG * STEPS
    path = mech.drive(mech.start, {mech.joint("crank"): np.pi - np.radians(last_deg)})
    check_path(mech.linkage.lengths, mech.start, path[-1], path, planner.DEFAULT_MAX_STEP)
    crank = np.unwrap(path[:, 3] + np.pi)  # the crank's direction O1 -> A
    assert np.all(np.diff(crank) > 0)  # the crank moves monotonically
    targets = np.radians(FIRST_DEG + STEP_DEG * np.arange(1, STEPS + 1))
    targets += 2 * np.pi * np.round((crank[0] - targets[0]) / (2 * np.pi))  # on the path's unwrapped branch
    pivots = mech.pivots(path)
    b = CubicSpline(crank, pivots[:, 2])(targets)  # B at pylinkage's crank angles
    a = CubicSpline(crank, pivots[:, 3])(targets)
    assert np.abs(b - sim[:, 3]).max() < 1e-6
    assert np.abs(a - sim[:, 2]).max() < 1e-6


def test_pylinkages_two_assembly_modes_are_nbars_two_components():
    up, down = _pylinkage(2.0), _pylinkage(-2.0)
    mech = _mechanism(up[0])
    assert mech.linkage.topology.kind == "two_components"
    other = mech.link_angles_of_pivots([down[0, 0], down[0, 1], down[0, 3], down[0, 2]])
    assert mech.linkage.components(mech.start) == -mech.linkage.components(other)
    # and the planner proves no motion joins them
    assert not planner.plan(mech.linkage.lengths, mech.start, other).exists


def test_the_other_assembly_is_the_mirror_with_the_driven_joint_kept():
    sim = _pylinkage(2.0)
    mech = _mechanism(sim[0])
    target = np.pi - np.radians(100.0)
    mirrored = mech.drive(mech.start, {0: target}, assembly="other")[-1]
    assert mech.linkage.residual(mirrored) <= planner.PATH_CLOSURE_TOL
    assert np.isclose(planner.wrap(mech.joint_angles(mirrored)[0] - target), 0.0, atol=1e-12)
    assert mech.linkage.components(mirrored) == -mech.linkage.components(mech.start)
    # the same configuration as pylinkage's other assembly at that crank angle
    down = _pylinkage(-2.0)
    k = int(round((100.0 - FIRST_DEG) / STEP_DEG)) - 1
    assert np.abs(mech.pivots(mirrored)[0, 2] - down[k, 3]).max() < 1e-9


def test_a_driven_goal_that_cannot_close_names_the_joints():
    mech = Mechanism.from_pivots([[0, 0], [3, 0], [3.5, 1.9], [0.87, 0.5]], joint_names=["crank", "O2", "B", "A"])
    # fix the rocker's ground joint and the coupler-rocker joint so that the welded body reaches too far
    with pytest.raises(DriveError, match=r"no closed configuration has joints O2, B at those values"):
        mech.drive(mech.start, {1: 0.0, 2: 0.0})


def test_driving_a_rocker_past_its_dead_point_is_refused_with_the_reason():
    sim = _pylinkage(2.0)
    mech = _mechanism(sim[0])
    q = mech.joint_angles(mech.start)
    with pytest.raises(DriveError, match=r"stops at a singular configuration .* not reachable in start's assembly"):
        mech.drive(mech.start, {1: q[1] + 2 * np.pi})  # a rocker cannot turn fully: its dead points stop it


def test_joint_angles_pivots_and_coupler_points_by_hand():
    # a unit square, counter-clockwise: every joint turns by +90 degrees
    mech = Mechanism.from_pivots([[0, 0], [1, 0], [1, 1], [0, 1]],
                                 coupler_points=[{"name": "mid", "link": 2, "along": 0.5, "normal": 0.25}])
    assert mech.joint_names == ("J0", "J1", "J2", "J3")
    assert np.allclose(mech.start, [0, np.pi / 2, np.pi, 3 * np.pi / 2])
    assert np.allclose(mech.joint_angles(mech.start), np.pi / 2)
    assert np.allclose(mech.pivots(mech.start)[0], [[0, 0], [1, 0], [1, 1], [0, 1]])
    # link 2 runs (1, 1) -> (0, 1); halfway is (0.5, 1), and R90 of its chord (-1, 0) is (0, -1)
    assert np.allclose(mech.coupler(mech.start)["mid"], [[0.5, 0.75]])
    assert np.allclose(mech.link_angles(mech.joint_angles(mech.start)), mech.start)
    shifted = Mechanism.from_pivots([[2, 3], [3, 3], [3, 4], [2, 4]])
    assert np.allclose(shifted.pivots(shifted.start)[0], [[2, 3], [3, 3], [3, 4], [2, 4]])


def test_limit_violations_list_the_first_samples():
    mech = Mechanism.from_pivots([[0, 0], [1, 0], [1, 1], [0, 1]], joint_names=list("ABCD"),
                                 joint_limits=[None, [0.0, 1.6], None, None])
    path = np.array([mech.start, mech.start + [0, 0.1, 0, 0]])  # joint B: pi/2 then pi/2 + 0.1
    found = mech.limit_violations(path)
    assert found == [{"joint": "B", "sample": 1, "value": pytest.approx(np.pi / 2 + 0.1), "limit": 1.6}]


def test_the_four_bar_report_against_the_law_of_cosines():
    sim = _pylinkage(2.0)
    mech = _mechanism(sim[0])
    path = mech.drive(mech.start, {0: mech.joint_angles(mech.start)[0] - 2 * np.pi})  # one full crank turn
    report = four_bar_report(mech, path, input_joint=0)
    # cos(mu) = (b^2 + c^2 - g^2 - a^2 +- 2 g a) / (2 b c) at the crank's extreme positions
    extremes = np.arccos([(COUPLER**2 + ROCKER**2 - GROUND**2 - CRANK**2 + s * 2 * GROUND * CRANK) / (2 * COUPLER * ROCKER)
                          for s in (1, -1)])
    assert report["transmission_angle_min"] == pytest.approx(extremes.min(), abs=2e-3)
    assert report["transmission_angle_max"] == pytest.approx(extremes.max(), abs=2e-3)
    assert report["dead_points"] == []  # a crank-rocker driven by its crank has none
    assert 0.0 < singularity_distance(mech.linkage, path).min() < 1.0
    flat = np.array([[0.0, 0.0, np.pi, np.pi]])  # every moving link parallel: singular
    assert singularity_distance(planner.Linkage([2.0, 1.0, 2.0, 1.0]), flat)[0] == pytest.approx(0.0, abs=1e-7)


@pytest.mark.parametrize("pivots, names, limits, points, match", [
    ([[0, 0], [1, 0]], None, None, (), r"expected `mechanism.pivots` of shape \(n, 2\) with n >= 3, got \(2, 2\)"),
    ([[0, 0], [0, 0], [1, 1]], None, None, (), r"pivots 0 and 1 coincide: link 0 would have length 0"),
    ([[0, 0], [1, 0], [0, 1]], ["a", "b"], None, (), r"`mechanism.joint_names` has 2 names for 3 joints"),
    ([[0, 0], [1, 0], [0, 1]], ["a", "b", "a"], None, (), r"`mechanism.joint_names` repeats 'a'"),
    ([[0, 0], [1, 0], [0, 1]], None, [None, [1, 0], None], (), r"`mechanism.joint_limits\[1\]` must be finite \[lo, hi\]"),
    ([[0, 0], [1, 0], [0, 1]], None, None, [{"name": "p", "link": 3, "along": 0, "normal": 0}],
     r"`mechanism.coupler_points\[0\].link` is 3: links are 0..2"),
])
def test_malformed_mechanisms_are_refused(pivots, names, limits, points, match):
    with pytest.raises(MechanismError, match=match):
        Mechanism.from_pivots(pivots, names, limits, points)


def test_unknown_joints_and_mismatched_pivots_are_refused():
    mech = Mechanism.from_pivots([[0, 0], [1, 0], [1, 1], [0, 1]], joint_names=list("ABCD"))
    assert mech.joint("C") == 2 and mech.joint(3) == 3 and mech.joint("1") == 1
    with pytest.raises(MechanismError, match=r"no joint 'E': joints are A, B, C, D \(or 0..3\)"):
        mech.joint("E")
    with pytest.raises(planner.ConfigurationError, match=r"gives link 1 the length 2, not 1"):
        mech.link_angles_of_pivots([[0, 0], [1, 0], [1, 2], [0, 1]])
    # a coupler point halfway along link 2 and a quarter of its length to its left
    square = Mechanism.from_pivots([[0, 0], [1, 0], [1, 1], [0, 1]], coupler_points=[CouplerPoint("p", 2, 0.5, 0.25)])
    assert np.allclose(square.coupler(square.start)["p"], [0.5 - 0.0, 1.0 - 0.25])  # link 2 runs from (1, 1) to (0, 1)


def test_the_mechanism_resolves_every_form_of_a_configuration():
    """Link angles, joint angles and pivots of one configuration give the same link angles (the
    pivots recomputed from first principles), and `Mechanism.plan` takes any form of start and
    goal, driven joints included (in degrees with `scale`)."""
    pivots = np.array([[0, 0], [3, 0], [3.49, 1.94], [0.82, 0.57]])
    mech = Mechanism.from_pivots(pivots, joint_names=["crank", "O2", "B", "A"])
    theta = mech.start
    chords = np.roll(pivots, -1, axis=0) - pivots
    assert np.allclose(np.arctan2(chords[:, 1], chords[:, 0]) % (2 * np.pi), theta % (2 * np.pi))
    q = mech.joint_angles(theta)
    for form in (theta.tolist(), {"link_angles": theta.tolist()}, {"joint_angles": q.tolist()}, {"pivots": pivots.tolist()}):
        assert np.allclose(np.exp(1j * mech.configuration_of(form, "start")), np.exp(1j * theta), atol=1e-12), form
    assert np.allclose(mech.configuration_of({"joint_angles": np.degrees(q).tolist()}, scale=np.pi / 180), theta)
    with pytest.raises(planner.ConfigurationError, match=r"`goal` must be link angles, .* got keys \['angles'\]"):
        mech.configuration_of({"angles": [0, 0, 0, 0]}, "goal")
    with pytest.raises(planner.ConfigurationError, match=r"expected `start.joint_angles` as 4 finite angles, got shape \(3,\)"):
        mech.configuration_of({"joint_angles": [0, 1, 2]}, "start")
    driven = mech.plan(None, {"joints": {"crank": -60}}, scale=np.pi / 180)
    same = mech.plan_to_joints(theta, {0: np.radians(-60)})
    assert np.array_equal(driven.path, same.path)
    back = mech.plan({"joint_angles": mech.joint_angles(driven.path[-1]).tolist()}, {"pivots": pivots.tolist()})
    assert back.exists and np.allclose(mech.pivots(back.path[-1])[0], pivots, atol=1e-9)


def test_dead_points_between_samples_are_found_and_located(rng):
    from planner.mechanism import four_bar_report

    crossing_plans = 0
    for i in range(160):
        p = random_problem(4, "grashof" if i % 2 else "non_grashof", rng)
        planned = planner.plan(p.lengths, p.start, p.goal, max_step=0.05)
        if not planned.exists:
            continue
        mech = planner.Mechanism.from_lengths(p.lengths)
        # from first principles: the signed angle between coupler (link 2) and output (link 3) vectors
        th = planned.path
        cpl = np.stack([np.cos(th[:, 2]), np.sin(th[:, 2])], 1)
        out = np.stack([np.cos(th[:, 3]), np.sin(th[:, 3])], 1)
        angle = np.unwrap(np.arctan2(cpl[:, 0] * out[:, 1] - cpl[:, 1] * out[:, 0], (cpl * out).sum(1)))
        level = np.floor(angle / np.pi)
        crossings = np.flatnonzero(level[1:] != level[:-1])
        reported = four_bar_report(mech, th, 1)["dead_points"]
        crossing_plans += crossings.size > 0
        located = [d["between"][0] + d["fraction"] for d in reported]  # sample k + fraction along the motion
        for k in crossings[:10]:
            assert any(k - 1e-9 <= x <= k + 1 + 1e-9 for x in located), (k, reported)  # a sample at it: either side
        for d in reported:
            k, t = d["between"][0], d["fraction"]
            at = angle[k] + t * (angle[d["between"][1]] - angle[k])  # the located point, by the same line
            assert abs(at - np.pi * np.round(at / np.pi)) < 1e-3 + 1e-9
            assert d["transmission_angle"] in (0.0, np.pi) and d["sample"] in d["between"]
    assert crossing_plans >= 20  # a third of random four-bar plans cross one


def test_a_rocker_touching_its_dead_point_is_reported_at_the_sample():
    from planner.mechanism import dead_points

    touch = np.array([0.5, 0.1, 1e-4, 0.1, 0.5])  # comes within 1e-3 of 0 and turns back
    assert dead_points(touch) == [{"between": [2, 2], "fraction": 0.0, "sample": 2, "transmission_angle": np.pi}]
    cross = np.array([3.0, 3.1, 3.2, 3.3])  # crosses pi between samples 1 and 2
    found = dead_points(cross)
    assert [d["between"] for d in found] == [[1, 2]] and found[0]["transmission_angle"] == 0.0
    assert found[0]["fraction"] == pytest.approx((np.pi - 3.1) / 0.1)
