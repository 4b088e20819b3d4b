"""Hypothesis: arbitrary valid problems give valid answers, symmetric in start and goal."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import planner
from planner.random import random_configuration
from tests.truth import check_path, truth_exists

lengths_st = st.lists(st.floats(0.02, 1.0, allow_nan=False), min_size=3, max_size=12)


@st.composite
def problems(draw):
    lengths = np.array(draw(lengths_st))
    kind = planner.topology(lengths).kind
    assume(kind in ("connected", "two_components"))
    base = draw(st.floats(-np.pi, np.pi))
    start = random_configuration(lengths, np.random.default_rng(draw(st.integers(0, 2**32 - 1))), base)
    if draw(st.booleans()):
        goal = random_configuration(lengths, np.random.default_rng(draw(st.integers(0, 2**32 - 1))), base)
    else:  # the mirror image across the base line: the other component when there are two
        goal = 2 * base - start
    return lengths, start, goal


common = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@common
@given(problems(), st.sampled_from(["fast", "paper"]), st.floats(0.01, 1.0))
def test_valid_problems_get_valid_answers(problem, strategy, max_step):
    lengths, start, goal = problem
    res = planner.plan(lengths, start, goal, max_step=max_step, strategy=strategy)
    assert res.exists == truth_exists(lengths, start, goal)
    if res.exists:
        check_path(lengths, start, goal, res.path, max_step)
    else:
        assert res.path is None and res.reason


@common
@given(problems(), st.sampled_from(["fast", "paper"]))
def test_existence_is_symmetric(problem, strategy):
    lengths, start, goal = problem
    forward = planner.plan(lengths, start, goal, strategy=strategy)
    backward = planner.plan(lengths, goal, start, strategy=strategy)
    assert forward.exists == backward.exists
    if backward.exists:
        check_path(lengths, goal, start, backward.path, 0.05)


@common
@given(problems())
def test_start_equal_to_goal(problem):
    lengths, start, _ = problem
    res = planner.plan(lengths, start, start)
    assert res.exists
    check_path(lengths, start, start, res.path, 0.05)
