"""Large linkages: 2,000 links of both classes (10,000 with NBAR_FULL=1), validated."""

from __future__ import annotations

import os

import numpy as np
import pytest

import planner
from planner.random import random_problem
from tests.truth import check_path, truth_exists

N = 10_000 if os.environ.get("NBAR_FULL") == "1" else 2_000


@pytest.mark.slow
@pytest.mark.parametrize("family", ["three_long", "connected", "log_uniform", "near_critical"])
def test_large_linkages(family):
    rng = np.random.default_rng(len(family))
    for _ in range(2):
        p = random_problem(N, family, rng)
        res = planner.plan(p.lengths, p.start, p.goal)
        assert res.exists == truth_exists(p.lengths, p.start, p.goal)
        if res.exists:
            check_path(p.lengths, p.start, p.goal, res.path, 0.05)
            assert len(res.moves) <= 6


@pytest.mark.slow
def test_paper_strategy_at_200_links():
    p = random_problem(200, "connected", np.random.default_rng(5))
    res = planner.plan(p.lengths, p.start, p.goal, strategy="paper")
    check_path(p.lengths, p.start, p.goal, res.path, 0.05)
    assert sum(m.kind == "accordion" for m in res.moves) >= 150
