"""The refiner: valid, smoother, kink-free, component-preserving paths; fallback that loses
nothing; rejected bad input; timing within its limits and at rest at both ends."""

from __future__ import annotations

import re

import numpy as np
import pytest

import planner
import refine
from planner.random import random_problem
from refine import PathError, RefineError, RefineOptionError
from tests.truth import check_path, fewest_samples, long_three, truth_component

#: TOPP-RA enforces the limits at the samples; velocities are exact there, accelerations use
#: the piecewise-constant path acceleration of the segment ahead (the last sample the one before).
VEL_TOL = 1e-6
ACC_TOL = 1e-3


def _planned(n, family, strategy, rng):
    while True:
        p = random_problem(n, family, rng)
        res = planner.plan(p.lengths, p.start, p.goal, strategy=strategy)
        if res.exists:
            return p, res


@pytest.mark.parametrize("strategy", ["fast", "paper"])
@pytest.mark.parametrize("n", [4, 6, 12, 30, 50])
def test_refined_planner_paths_are_valid_smoother_and_keep_the_component(n, strategy, rng):
    for family in ("connected", "three_long") if n > 4 else ("non_grashof", "grashof"):
        p, planned = _planned(n, family, strategy, rng)
        out = refine.refine(p.lengths, planned.path, knots=48)
        check_path(p.lengths, p.start, p.goal, out.path, 0.05)
        m = out.metrics
        assert out.status in ("optimal", "acceptable"), out.message  # a fallback would skip the rest
        assert m["closure_residual_max"] <= 1e-9 and m["max_step"] <= 0.05
        # a four-bar's C-space is a curve: refining moves only where the samples lie on it, and
        # the measure sees that placement (after / before 0.90-1.14 over 44 four-bar plans)
        assert m["smoothness_after"] <= m["smoothness_before"] * (1.15 if n == 4 else 1.01) + 1e-9
        # samples at equal steps, not per knot interval (that cost up to 1.7 times the fewest)
        assert out.path.shape[0] <= 1.1 * fewest_samples(out.path, [(0, out.path.shape[0] - 1)], 0.05) + 1
        if long_three(p.lengths) is not None:
            comps = {truth_component(p.lengths, row) for row in out.path}
            assert comps == {truth_component(p.lengths, p.start)}


@pytest.mark.parametrize("strategy", ["fast", "paper"])
def test_accordion_kinks_are_smoothed_away(strategy, rng):
    for n in (6, 10, 20):
        p, planned = _planned(n, "connected", strategy, rng)
        out = refine.refine(p.lengths, planned.path)
        assert out.status in ("optimal", "acceptable")
        m = out.metrics
        assert m["smoothness_after"] < 0.5 * m["smoothness_before"]
        assert m["max_kink_after"] < m["max_kink_before"]


def test_user_path_is_accepted(six_bars):
    # any valid path, not only the planner's: here a dense torus geodesic of a three-long-link six-bar
    p = six_bars["two_components"]
    goal = p.start.copy()
    goal[3:] += np.array([0.6, -0.4, 0.3])
    goal = planner.project_closure(p.lengths, goal)
    path = planner.plan(p.lengths, p.start, goal, max_step=0.01).path
    out = refine.refine(p.lengths, path[::3], max_step=0.05)
    check_path(p.lengths, p.start, goal, out.path, 0.05)


def test_second_request_of_the_same_shape_uses_the_cache_whatever_its_time_limit(rng):
    from refine import _transcription

    p1, r1 = _planned(7, "connected", "fast", rng)
    p2, r2 = _planned(7, "connected", "fast", rng)
    refine.refine(p1.lengths, r1.path, knots=37, solver="ipopt", time_limit_s=20)
    second = refine.refine(p2.lengths, r2.path, knots=37, solver="ipopt", time_limit_s=7)
    assert second.metrics["solver"] == "ipopt"
    assert second.metrics["cached"] and second.metrics["build_seconds"] < 1e-3
    check_path(p2.lengths, p2.start, p2.goal, second.path, 0.05)
    assert (7, 37, False, False, 200, 1e-9, 0) in _transcription.cached_keys()  # no time limit in the key


def test_the_transcription_cache_is_a_bounded_lru():
    from refine import _transcription

    before = _transcription._CACHE.size
    try:
        _transcription.set_cache_size(2)
        for knots in (5, 6, 7):
            _transcription.get(4, knots, False, 10, 1e-9)
        assert _transcription.cached_keys() == [(4, 6, False, False, 10, 1e-9, 0), (4, 7, False, False, 10, 1e-9, 0)]
        _transcription.get(4, 6, False, 10, 1e-9)  # used again: now the most recent
        _transcription.get(4, 8, False, 10, 1e-9)
        assert _transcription.cached_keys() == [(4, 6, False, False, 10, 1e-9, 0), (4, 8, False, False, 10, 1e-9, 0)]
        with pytest.raises(ValueError, match="the cache size must be at least 1, got 0"):
            _transcription.set_cache_size(0)
    finally:
        _transcription.set_cache_size(before)


@pytest.mark.parametrize("kwargs, reason, iterate", [({"max_iter": 1}, "did not converge", True),
                                                     ({"time_limit_s": 1e-6}, "time limit of 1e-06 s", False)])
def test_forced_failure_falls_back_to_the_valid_input(kwargs, reason, iterate, six_bars):
    p = six_bars["connected"]
    planned = planner.plan(p.lengths, p.start, p.goal, strategy="paper")
    out = refine.refine(p.lengths, planned.path, **kwargs)
    assert out.status == "fallback" and reason in out.message
    assert np.array_equal(out.path, planned.path)
    if iterate:
        assert out.knots is not None  # the failed iterate is kept
    check_path(p.lengths, p.start, p.goal, out.path, 0.05)


def test_timing_respects_limits_and_rests_at_both_ends(six_bars):
    p = six_bars["connected"]
    vmax = np.array([1.0, 0.8, 1.2, 0.5, 2.0, 1.0])
    amax = 3.0
    _, out = refine.plan_and_refine(p.lengths, p.start, p.goal, limits={"velocity": vmax, "acceleration": amax})
    assert out.metrics["timing"] == "topp_ra"
    assert out.times[0] == 0.0 and np.all(np.diff(out.times) >= 0)
    assert np.all(np.abs(out.velocities) <= vmax * (1 + VEL_TOL))
    assert np.all(np.abs(out.accelerations) <= amax * (1 + ACC_TOL))
    assert np.abs(out.velocities[[0, -1]]).max() < 1e-9
    # the velocities are those of the path: joint-angle differences over time differences
    q = refine.joint_angles(out.path)
    mid = np.diff(q, axis=0) / np.diff(out.times)[:, None]
    avg = 0.5 * (out.velocities[1:] + out.velocities[:-1])
    assert np.allclose(mid, avg, atol=0.05 * vmax.max())
    # some joint is at its limit somewhere: time-optimal, not merely feasible
    assert np.max(np.abs(out.velocities) / vmax) > 0.99 or np.max(np.abs(out.accelerations) / amax) > 0.99


def test_unit_duration_without_limits(six_bars):
    p = six_bars["connected"]
    _, out = refine.plan_and_refine(p.lengths, p.start, p.goal)
    assert out.metrics["timing"] == "unit_duration"
    assert out.times[0] == 0.0 and out.times[-1] == pytest.approx(1.0)


def test_plan_and_refine_without_a_path(six_bars):
    p = six_bars["two_components"]
    planned, out = refine.plan_and_refine(p.lengths, p.start, p.goal)
    assert not planned.exists and out is None


def test_invalid_input_paths_are_rejected(six_bars):
    p = six_bars["connected"]
    path = planner.plan(p.lengths, p.start, p.goal).path
    bent = path.copy()
    bent[10, 2] += 0.01
    with pytest.raises(PathError, match=r"`path\[10\]` does not close: relative closure residual"):
        refine.refine(p.lengths, bent)
    with pytest.raises(PathError, match=r"`path` jumps by .* rad between samples \d+ and \d+, more than max_step = 0.05"):
        refine.refine(p.lengths, path[::5])
    with pytest.raises(PathError, match=r"`path` does not end at `goal`: off by"):
        refine.refine(p.lengths, path, goal=p.start)
    with pytest.raises(PathError, match=r"expected `path` of shape \(K, 6\) with K >= 2, got \(5,\)"):
        refine.refine(p.lengths, path[0, :5])
    nan = path.copy()
    nan[3, 1] = np.nan
    with pytest.raises(PathError, match=r"`path\[3\]\[1\]` is nan"):
        refine.refine(p.lengths, nan)
    moved = path + np.linspace(0, 0.01, path.shape[0])[:, None]
    with pytest.raises(PathError, match=r"does not close|base angle"):
        refine.refine(p.lengths, moved)


def test_component_switch_is_rejected():
    # nearly flat long links (L2 + L3 just above half), the short link on the base line: the
    # mirror image lies in the other component, less than 1 rad away
    lengths = np.array([1.0, 0.53, 0.5, 0.01])
    gap = 1.01  # links 1 and 2 span from (1.01, 0) back to the base joint
    a1 = np.arccos((gap**2 + 0.53**2 - 0.5**2) / (2 * gap * 0.53))
    p2 = np.array([gap, 0.0]) + 0.53 * np.array([np.cos(np.pi - a1), np.sin(np.pi - a1)])
    up = np.array([0.0, np.pi - a1, np.arctan2(-p2[1], -p2[0]), 0.0])
    down = up + planner.wrap(-up - up)  # the mirror image, on the branch next to `up`
    assert planner.closure_residual(lengths, np.array([up, down])).max() < 1e-12
    assert planner.component(lengths, up) != planner.component(lengths, down)
    assert np.abs(down - up).max() < 1.0
    with pytest.raises(PathError, match=r"changes component at sample 1"):
        refine.refine(lengths, np.array([up, down]), max_step=1.0)


@pytest.mark.parametrize("kwargs, message", [
    ({"knots": 2}, r"`knots` must be an integer in \[3, 2000\], got 2"),
    ({"knots": 10.5}, r"`knots` must be an integer"),
    ({"max_step": 0.0}, r"`max_step` must be a number in \[0.0001, 1\]"),
    ({"time_limit_s": 0}, r"`time_limit_s` must be a number in \(0, 3600\], got 0"),
    ({"options": refine.RefineOptions(), "knots": 2}, r"`knots` must be an integer in \[3, 2000\], got 2"),
    ({"max_iter": 0}, r"`max_iter` must be an integer in \[1, 10000\]"),
    ({"limits": {"velocity": 1.0}}, r"give both `limits.velocity` and `limits.acceleration`"),
    ({"limits": {"velocity": [1.0, 2.0], "acceleration": 1.0}}, r"expected `limits.velocity` scalar or of shape \(6,\), got \(2,\)"),
    ({"limits": {"velocity": 1.0, "acceleration": -1.0}}, r"`limits.acceleration\[0\]` is -1.0: limits must be positive"),
    ({"limits": {"speed": 1.0}}, r"`limits` takes 'velocity', 'acceleration' and 'torque', got \['speed'\]"),
])
def test_bad_options_are_rejected(kwargs, message, six_bars):
    p = six_bars["connected"]
    path = planner.plan(p.lengths, p.start, p.goal).path
    with pytest.raises(RefineOptionError, match=message):
        refine.refine(p.lengths, path, **kwargs)


def test_bad_lengths_are_a_refine_error():
    with pytest.raises(RefineError, match=r"`lengths\[1\]` is -1.0"):
        refine.refine([1.0, -1.0, 1.0], np.zeros((2, 3)))


def test_keyword_options_override_the_options_object(six_bars):
    # refine(options=..., knots=...) used to ignore `knots` silently
    p = six_bars["connected"]
    path = planner.plan(p.lengths, p.start, p.goal).path
    out = refine.refine(p.lengths, path, knots=23, options=refine.RefineOptions(knots=40, max_iter=300))
    assert out.metrics["knots"] == 23 and out.knots.shape == (23, 6)
    assert refine.RefineOptions(knots=40).replace(knots=None, max_iter=7) == refine.RefineOptions(knots=40, max_iter=7)
    with pytest.raises(RefineOptionError, match=r"unknown refine options \['speed'\]"):
        refine.RefineOptions().replace(speed=1)


@pytest.mark.parametrize("name, value", [("time_limit_s", None), ("knots", "many"), ("tol", [1e-9])])
def test_options_of_the_wrong_type_are_option_errors(name, value):
    # RefineOptions(time_limit_s=None) used to escape as a raw TypeError
    with pytest.raises(RefineOptionError, match=rf"`{name}` must be (a number|an integer) in .*, got {re.escape(repr(value))}") as exc:
        refine.RefineOptions(**{name: value})
    assert exc.value.field == name


def test_status_is_the_enum_and_equals_its_value(six_bars):
    p = six_bars["connected"]
    _, out = refine.plan_and_refine(p.lengths, p.start, p.goal, knots=30)
    assert isinstance(out.status, refine.Status) and out.status in (refine.Status.OPTIMAL, refine.Status.ACCEPTABLE)
    assert out.status == out.status.value and out.metrics["status"] == out.status.value


def test_errors_name_their_field_and_survive_pickling(six_bars):
    import pickle

    p = six_bars["connected"]
    path = planner.plan(p.lengths, p.start, p.goal).path
    for call, field in [(lambda: refine.refine(p.lengths, path[::5]), "path"),
                        (lambda: refine.refine(p.lengths, path, limits={"speed": 1}), "limits"),
                        (lambda: refine.refine(p.lengths, path, max_iter=0), "max_iter"),
                        (lambda: refine.refine([1.0, -1.0, 1.0], path), "lengths")]:
        with pytest.raises(RefineError) as exc:
            call()
        again = pickle.loads(pickle.dumps(exc.value))
        assert (exc.value.field, again.field, str(again), type(again)) == (field, field, str(exc.value), type(exc.value))


def test_the_transcription_packs_by_name():
    from refine import _transcription

    tr, _ = _transcription.get(5, 6, True, 10, 1e-9)
    lengths = np.arange(1.0, 6.0)
    start, goal = np.arange(5.0), -np.arange(5.0)
    params = tr.parameters(lengths, start, goal, 0.5, np.eye(5)[1], np.eye(5)[3], -1.0)
    assert params.size == tr.solver.size_in("p")[0]
    assert np.array_equal(tr.params.unpack(params, "start"), start[1:])
    assert np.array_equal(tr.params.unpack(params, "goal"), goal[1:]) and tr.params.unpack(params, "weight")[0] == 0.5
    inner = np.arange(20.0).reshape(4, 5)
    x0 = tr.initial_guess(inner, lengths, np.eye(5)[1], np.eye(5)[3])
    assert x0.size == tr.solver.size_in("x0")[0] and np.array_equal(tr.angles(x0), inner[:, 1:])
    assert np.array_equal(tr.variables.unpack(x0, "v"), inner[:, 3])
    lbg, ubg = tr.bounds(0.3, -0.2, 7.0)
    assert lbg.size == ubg.size == tr.solver.size_in("lbg")[0]
    assert np.all(tr.rows.unpack(ubg, "step") == 0.3) and np.all(tr.rows.unpack(lbg, "cross") == -0.2)
    assert np.all(tr.rows.unpack(ubg, "spread") == 7.0) and np.all(tr.rows.unpack(lbg, "closure") == 0.0)
    plain, _ = _transcription.get(5, 6, False, 10, 1e-9)  # without margins: angles, closure and steps only
    assert [name for name, _ in plain.rows.blocks] == ["closure", "step"]
    assert plain.parameters(lengths, start, goal, 0.5).size == plain.solver.size_in("p")[0]
    assert np.array_equal(plain.angles(plain.initial_guess(inner, lengths)), inner[:, 1:])


def test_joint_limits_are_constraints_when_the_smoothing_breaks_them(six_bars):
    """Limits at the planned path's own range (plus 1e-3 rad): the unconstrained smoothing leaves
    them; with them, refine re-solves with joint rows and every dense sample keeps them."""
    p = six_bars["connected"]
    path = planner.plan(p.lengths, p.start, p.goal).path
    mech = planner.Mechanism.from_lengths(p.lengths)
    q = mech.joint_angles(path)
    limits = [[float(lo) - 1e-3, float(hi) + 1e-3] for lo, hi in zip(q.min(axis=0), q.max(axis=0))]
    limited = planner.Mechanism.from_lengths(p.lengths, joint_limits=limits)
    free = refine.refine(p.lengths, path, knots=40)
    assert limited.limit_violations(free.path)  # the test means something: smoothing alone breaks them
    out = refine.refine(p.lengths, path, knots=40, joint_limits=limits)
    assert out.status in (refine.Status.OPTIMAL, refine.Status.ACCEPTABLE), out.message
    assert "joint-limit rows" in out.message and out.metrics["joint_limits"] == "kept"
    assert limited.limit_violations(out.path) == []
    check_path(p.lengths, p.start, p.goal, out.path, 0.05)
    assert out.metrics["smoothness_after"] < out.metrics["smoothness_before"]
