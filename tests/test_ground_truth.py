"""On thousands of seeded random problems, `exists` equals the topology table and every path
passes the independent validator, for both strategies."""

from __future__ import annotations

import os

import numpy as np
import pytest

import planner
from planner.random import FAMILIES, random_problem
from tests.truth import check_path, truth_exists

FULL = os.environ.get("NBAR_FULL") == "1"


def _problems(count: int, seed: int, n_max: int):
    """`count` problems cycling through every family, n from 3 to `n_max`."""
    rng = np.random.default_rng(seed)
    families = list(FAMILIES)
    out = []
    k = 0
    while len(out) < count:
        family = families[k % len(families)]
        k += 1
        smallest = FAMILIES[family][0]
        n = 4 if family in ("grashof", "non_grashof") else int(rng.integers(smallest, n_max + 1))
        out.append(random_problem(n, family, rng))
    return out


PROBLEMS = _problems(2000, seed=2026, n_max=60)


def _plan(p, **options):
    """`planner.plan` of `p`, or None for the one refusal a valid problem may get: lengths inside the
    non-manifold band (within 1e-9 of L2 + L3 = 1/2), a 422 that states the margin."""
    try:
        return planner.plan(p.lengths, p.start, p.goal, **options)
    except planner.LengthsError as exc:
        assert p.family == "boundary_band" and "inside the band of 1e-09" in str(exc), exc
        return None


@pytest.mark.parametrize("strategy", ["fast", "paper"])
def test_random_problems_match_topology_and_validate(strategy):
    counts = {"path": 0, "no_path": 0}
    # the paper strategy costs ten times the fast one: CI takes every other problem, NBAR_FULL=1 all
    problems = PROBLEMS if strategy == "fast" or FULL else PROBLEMS[::2]
    for k, p in enumerate(problems):
        res = _plan(p, strategy=strategy)
        if res is None:
            continue
        expected = truth_exists(p.lengths, p.start, p.goal)
        assert res.exists == expected, f"problem {k} ({p.family}, n={p.lengths.size})"
        if res.exists:
            counts["path"] += 1
            check_path(p.lengths, p.start, p.goal, res.path, 0.05)
            assert res.moves[0].start == 0 and res.moves[-1].end == res.path.shape[0] - 1
        else:
            counts["no_path"] += 1
            assert res.path is None and "different components" in res.reason
    assert counts["path"] > 250 and counts["no_path"] > 50, counts


def test_every_family_and_size_is_covered():
    families = {p.family for p in PROBLEMS}
    sizes = {p.lengths.size for p in PROBLEMS}
    assert families == set(FAMILIES)
    assert min(sizes) == 3 and max(sizes) == 60


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["fast", "paper"])
def test_more_problems_with_other_steps(strategy):
    count = 2000 if FULL else 200
    for k, p in enumerate(_problems(count, seed=77, n_max=40 if strategy == "paper" else 120)):
        max_step = [0.01, 0.05, 0.2, 1.0][k % 4]
        res = _plan(p, max_step=max_step, strategy=strategy)
        if res is None:
            continue
        assert res.exists == truth_exists(p.lengths, p.start, p.goal)
        if res.exists:
            check_path(p.lengths, p.start, p.goal, res.path, max_step)
