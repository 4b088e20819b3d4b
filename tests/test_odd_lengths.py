"""The planner on odd lengths: very short links (every chain planned correctly, checked against
tests/truth.py, or refused with a `LengthsError` naming the link when its plan fails because of
it; never a 500), the non-manifold band around L2 + L3 = 1/2 (a path, or a 422 that states the
margin), and non-generic lengths."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import planner
from planner.random import random_configuration, random_problem
from service.http.app import create_app
from service.settings import Settings
from tests.strict import StrictClient
from tests.truth import check_path, long_three, truth_component, truth_exists


@pytest.fixture(scope="module")
def client():
    with StrictClient(create_app(Settings(workers=1, queue=4))) as c:
        yield c


def planned_or_refused(lengths, start, goal, max_samples: int | None = None) -> bool:
    """True when `lengths` plan from `start` to `goal` as tests/truth.py says they must (a path
    that passes its check, or no path exactly when start and goal lie in different components);
    False when they are refused with a `LengthsError` that names a link shorter than
    `MIN_LINK_RATIO` of the sum of the lengths, or (with `max_samples`) with a `WorkLimitError` when the
    path needs more samples than that. Anything else fails."""
    lengths = np.asarray(lengths, dtype=float)
    try:
        result = planner.plan(lengths, start, goal, max_samples=max_samples)
    except planner.WorkLimitError as exc:
        assert max_samples is not None and f"the path needs more than {max_samples} samples" in str(exc)
        return False
    except planner.LengthsError as exc:
        link = int(str(exc).split("`lengths[", 1)[1].split("]", 1)[0])
        assert lengths[link] < planner.MIN_LINK_RATIO * lengths.sum(), exc
        assert str(exc).startswith(f"`lengths[{link}]` is {lengths[link]:.3g}") and "failed its own check" in str(exc)
        assert exc.field == "lengths"
        return False
    assert result.exists == truth_exists(lengths, start, goal)
    if result.exists:
        check_path(lengths, start, goal, result.path, 0.05)
    return True


@pytest.mark.parametrize("ratio", [1e-12, 1e-9, 1e-7, 9.9e-7])
def test_a_six_bar_with_a_tiny_link_plans_or_is_refused_naming_it(ratio, client):
    lengths = [1.0, ratio, 0.8, 0.7, 0.6, 0.5]
    rng = np.random.default_rng(0)
    outcomes = []
    for _ in range(12):
        start, goal = random_configuration(lengths, rng), random_configuration(lengths, rng)
        outcomes.append(planned_or_refused(lengths, start, goal))
        r = client.post("/v1/plan", json={"lengths": lengths, "start": start.tolist(), "goal": goal.tolist()})
        if outcomes[-1]:
            assert r.status_code == 200 and r.json()["exists"]
        else:
            assert r.status_code == 422 and f"`lengths[1]` is {ratio:.3g}" in str(r.json()["detail"])
    assert any(outcomes)  # short links are not refused up front


@settings(max_examples=int(os.environ.get("NBAR_ODD_EXAMPLES", "60")), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(exponents=st.lists(st.floats(-12.0, 0.0), min_size=3, max_size=60), seed=st.integers(0, 2**32 - 1))
def test_log_uniform_lengths_plan_correctly_or_name_the_link(exponents, seed):
    lengths = 10.0 ** np.asarray(exponents)
    # lengths inside the non-manifold band have their own test below (a path, or a 422 with the margin)
    assume(planner.topology(lengths).kind not in ("empty", "degenerate", "non_manifold"))
    rng = np.random.default_rng(seed)
    start = random_configuration(lengths, rng)
    goal = random_configuration(lengths, rng, float(start[0]))
    planned_or_refused(lengths, start, goal)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(int(os.environ.get("NBAR_ODD_LONG", "2"))))
def test_long_log_uniform_chains_plan_correctly_or_name_the_link(seed):
    """10,000 links log-uniform over twelve decades: half of them below `MIN_LINK_RATIO`, each
    flipping by up to pi along the path, so the exact path may need more samples than the
    service allows (its default `max_plan_cells`): then a `WorkLimitError` (413) says so."""
    rng = np.random.default_rng(seed)
    lengths = 10.0 ** rng.uniform(-12.0, 0.0, 10_000)
    assert (lengths < planner.MIN_LINK_RATIO * lengths.max()).mean() > 0.4  # most links are tiny
    start = random_configuration(lengths, rng)
    goal = random_configuration(lengths, rng, float(start[0]))
    planned_or_refused(lengths, start, goal, Settings().max_plan_cells // lengths.size)


@pytest.mark.parametrize("n", [10_000, 100_000])
def test_the_three_long_family_plans_again_at_many_links(n):
    rng = np.random.default_rng(n)
    p = random_problem(n, "three_long", rng)
    while planner.component(p.lengths, p.start) != planner.component(p.lengths, p.goal):
        p = random_problem(n, "three_long", rng)
    result = planner.plan(p.lengths, p.start, p.goal)
    check_path(p.lengths, p.start, p.goal, result.path, 0.05)


@pytest.mark.parametrize("n", [4, 6, 12, 50])
def test_a_link_at_the_limit_plans_correctly(n):
    rng = np.random.default_rng(n)
    for _ in range(10 if n < 50 else 4):
        p = random_problem(n, "tiny_link", rng)
        assert p.lengths.min() >= planner.MIN_LINK_RATIO * p.lengths.max()
        result = planner.plan(p.lengths, p.start, p.goal)
        three = long_three(p.lengths)
        assert result.exists == (three is None or truth_component(p.lengths, p.start) == truth_component(p.lengths, p.goal))
        if result.exists:
            check_path(p.lengths, p.start, p.goal, result.path, 0.05)


def test_a_six_bar_with_a_link_at_the_ratio_always_plans():
    lengths = np.array([1.0, 1e-6, 0.8, 0.7, 0.6, 0.5])
    rng = np.random.default_rng(0)
    for _ in range(20):
        start, goal = random_configuration(lengths, rng), random_configuration(lengths, rng)
        check_path(lengths, start, goal, planner.plan(lengths, start, goal).path, 0.05)


def test_the_non_manifold_band_gives_a_path_or_a_422_that_states_the_margin(client):
    rng = np.random.default_rng(7)
    refused = found = 0
    for _ in range(30):
        p = random_problem(int(rng.integers(4, 9)), "boundary_band", rng)
        topo = planner.topology(p.lengths)
        assert topo.kind == "non_manifold" and abs(topo.margin) <= 1e-9
        try:
            result = planner.plan(p.lengths, p.start, p.goal)
        except planner.LengthsError as exc:
            refused += 1
            # the fast strategy is refused only past the boundary, where the lengths as given have two
            # components, for start and goal apart
            assert topo.margin > 0 and truth_component(p.lengths, p.start) != truth_component(p.lengths, p.goal)
            assert f"L2 + L3 is {topo.margin:.3g} of the total above 1/2, inside the band of 1e-09" in str(exc)
            assert "start and goal lie in different ones" in str(exc)
            body = {"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist()}
            r = client.post("/v1/plan", json=body)
            assert r.status_code == 422 and "inside the band of 1e-09" in str(r.json()["detail"])
            continue
        found += 1
        assert result.exists
        check_path(p.lengths, p.start, p.goal, result.path, 0.05)
        if long_three(p.lengths) is not None:  # as given, two components: the path keeps to one
            assert {truth_component(p.lengths, row) for row in result.path} == {truth_component(p.lengths, p.start)}
    assert refused >= 3 and found >= 10


def test_non_generic_lengths_plan_through_their_singular_configurations():
    rng = np.random.default_rng(3)
    for n in (5, 6, 9):
        for _ in range(6):
            p = random_problem(n, "non_generic", rng)
            pairs = {(i, j) for i in range(n) for j in range(i + 1, n) if p.lengths[i] + p.lengths[j] == 0.5}
            assert pairs  # a pair of links is exactly half the total
            check_path(p.lengths, p.start, p.goal, planner.plan(p.lengths, p.start, p.goal).path, 0.05)
