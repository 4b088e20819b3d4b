"""The local baseline: it stays closed, never "succeeds" without a path, and can fail where the
complete planner finds one."""

from __future__ import annotations

import pytest

import planner
from planner.loop.local import LocalOptions, local_plan
from planner.random import random_problem
from tests.truth import residuals, truth_exists


def test_local_method_tracks_closure_and_never_beats_the_topology(rng):
    seen_fail_with_path = seen_success = 0
    for _ in range(60):
        p = random_problem(int(rng.integers(4, 9)), "uniform", rng)
        res = local_plan(p.lengths, p.start, p.goal)
        exists = truth_exists(p.lengths, p.start, p.goal)
        assert not (res.success and not exists)
        assert residuals(p.lengths, res.path).max() == pytest.approx(res.closure_max, abs=1e-12)
        if res.success:
            seen_success += 1
            assert res.goal_error <= 1e-3 and res.closure_max <= 1e-3
        elif exists:
            seen_fail_with_path += 1
            assert planner.plan(p.lengths, p.start, p.goal).exists
    assert seen_success and seen_fail_with_path


def test_local_method_checks_input(six_bars):
    p = six_bars["connected"]
    with pytest.raises(planner.ConfigurationError, match=r"expected `goal` of shape \(6,\)"):
        local_plan(p.lengths, p.start, p.goal[:3])
    assert local_plan(p.lengths, p.start, p.start).success
    assert not local_plan(p.lengths, p.start, p.goal, LocalOptions(max_iter=3)).success
