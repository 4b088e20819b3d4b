"""Every bad input is rejected with a `PlannerError` (a ValueError) that names the field."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest

import planner
from planner import ConfigurationError, LengthsError, OptionError, PlannerError, core


@pytest.fixture
def problem(six_bars):
    return six_bars["connected"]


def test_errors_are_value_errors():
    assert issubclass(PlannerError, ValueError)
    for cls in (LengthsError, ConfigurationError, OptionError, planner.ConstructionError):
        assert issubclass(cls, PlannerError)


@pytest.mark.parametrize(
    "lengths, message",
    [
        ([[1.0, 1.0], [1.0, 1.0]], r"expected `lengths` of shape \(n,\), got \(2, 2\)"),
        ([1.0, 1.0], r"`lengths` needs at least 3 links, got 2"),
        ([1.0, float("nan"), 1.0, 1.0], r"`lengths\[1\]` is nan: lengths must be finite"),
        ([1.0, 1.0, float("inf"), 1.0], r"`lengths\[2\]` is inf: lengths must be finite"),
        ([1.0, 1.0, 1.0, 0.0], r"`lengths\[3\]` is 0.0: lengths must be positive"),
        ([1.0, -2.0, 1.0, 1.0], r"`lengths\[1\]` is -2.0: lengths must be positive"),
        (["a", 1.0, 1.0], r"`lengths` must be a list of numbers"),
        ([5.0, 1.0, 1.0, 1.0], r"`lengths` admit no configuration: the longest link is 0.625 of the total"),
    ],
)
def test_bad_lengths(lengths, message):
    with pytest.raises(LengthsError, match=message):
        planner.plan(lengths, [0.0] * len(np.atleast_1d(lengths)), [0.0] * len(np.atleast_1d(lengths)))


def test_bad_lengths_in_topology():
    with pytest.raises(LengthsError, match=r"`lengths\[0\]` is -1.0"):
        planner.topology([-1.0, 1.0, 1.0])


def test_start_of_wrong_shape(problem):
    with pytest.raises(ConfigurationError, match=r"expected `start` of shape \(6,\), got \(5,\)"):
        planner.plan(problem.lengths, problem.start[:5], problem.goal)


def test_goal_of_wrong_shape(problem):
    with pytest.raises(ConfigurationError, match=r"expected `goal` of shape \(6,\), got \(6, 1\)"):
        planner.plan(problem.lengths, problem.start, problem.goal[:, None])


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("on", ["compiled", "numpy"])
@pytest.mark.filterwarnings("error")
def test_an_angle_that_is_not_finite_is_named_on_either_core_without_a_warning(problem, value, on):
    start = problem.start.copy()
    start[3] = value
    with contextlib.ExitStack() as stack:
        if on == "numpy":
            stack.enter_context(core.reference())
        with pytest.raises(ConfigurationError, match=rf"`start\[3\]` is {value}: angles must be finite"):
            planner.plan(problem.lengths, start, problem.goal)
        with pytest.raises(ConfigurationError, match=rf"`goal\[3\]` is {value}: angles must be finite"):
            planner.plan(problem.lengths, problem.start, start)


def test_start_that_does_not_close_gives_its_residual(problem):
    start = problem.start.copy()
    start[2] += 0.01
    with pytest.raises(ConfigurationError, match=r"`start` does not close: relative closure residual 2\.\d+e-03 > 1e-06"):
        planner.plan(problem.lengths, start, problem.goal)


def test_goal_that_does_not_close(problem):
    goal = problem.goal.copy()
    goal[4] += 1e-4
    with pytest.raises(ConfigurationError, match=r"`goal` does not close: relative closure residual"):
        planner.plan(problem.lengths, problem.start, goal)


def test_residual_within_tolerance_is_accepted(problem):
    start = problem.start.copy()
    start[2] += 1e-7  # residual about 2e-8 < 1e-6
    res = planner.plan(problem.lengths, start, problem.goal)
    assert res.exists and np.array_equal(res.path[0], start)


def test_different_base_angles(problem):
    goal = problem.goal + 0.3  # a rotated copy still closes, but the base moved
    with pytest.raises(ConfigurationError, match=r"`start\[0\]` = 0.0 and `goal\[0\]` = 0.3 differ by 3.000e-01 rad"):
        planner.plan(problem.lengths, problem.start, goal)


def test_base_angle_equal_modulo_two_pi(problem):
    goal = problem.goal + 2 * np.pi
    res = planner.plan(problem.lengths, problem.start, goal)
    assert res.exists


@pytest.mark.parametrize("max_step", [0.0, 5e-5, 1.5, -1.0, float("nan")])
def test_max_step_out_of_range(problem, max_step):
    with pytest.raises(OptionError, match=r"`max_step` must be in \[0.0001, 1\] radians"):
        planner.plan(problem.lengths, problem.start, problem.goal, max_step=max_step)


def test_max_step_not_a_number(problem):
    with pytest.raises(OptionError, match=r"`max_step` must be a number, got 'big'"):
        planner.plan(problem.lengths, problem.start, problem.goal, max_step="big")


def test_unknown_strategy(problem):
    with pytest.raises(OptionError, match=r"`strategy` must be one of \('fast', 'paper'\), got 'greedy'"):
        planner.plan(problem.lengths, problem.start, problem.goal, strategy="greedy")


def test_component_checks_its_input(six_bars):
    p = six_bars["two_components"]
    with pytest.raises(ConfigurationError, match=r"expected `theta` of shape \(6,\), got \(3,\)"):
        planner.component(p.lengths, p.start[:3])
    bent = p.start.copy()
    bent[1] += 0.5
    with pytest.raises(ConfigurationError, match=r"`theta` does not close"):
        planner.component(p.lengths, bent)
    with pytest.raises(LengthsError, match=r"admit no configuration"):
        planner.component([3.0, 1.0, 1.0], [0.0, 0.0, 0.0])
