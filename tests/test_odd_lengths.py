"""The planner on odd lengths: a very short link (planned correctly down to `MIN_LINK_RATIO` of
the longest, refused with a 422 below it), the non-manifold band around L2 + L3 = 1/2 (a path,
or a 422 that states the margin; never a 500), and non-generic lengths."""

from __future__ import annotations

import numpy as np
import pytest

import planner
from planner.random import random_configuration, random_problem
from service.http.app import create_app
from service.settings import Settings
from tests.strict import StrictClient
from tests.truth import check_path, long_three, truth_component


@pytest.fixture(scope="module")
def client():
    with StrictClient(create_app(Settings(workers=1, queue=4))) as c:
        yield c


@pytest.mark.parametrize("ratio", [1e-12, 1e-9, 1e-7, 9.9e-7])
def test_a_link_shorter_than_the_limit_is_refused_up_front(ratio, client):
    lengths = [1.0, ratio, 0.8, 0.7, 0.6, 0.5]
    message = rf"`lengths\[1\]` is {ratio:.3g}, {ratio:.3g} of the longest link: links shorter than 1e-06 of the longest"
    with pytest.raises(planner.LengthsError, match=message):
        planner.plan(lengths, [0.0] * 6, [0.0] * 6)
    r = client.post("/v1/plan", json={"lengths": lengths, "start": [0.0] * 6, "goal": [0.0] * 6})
    assert r.status_code == 422 and "links shorter than 1e-06 of the longest are not supported" in str(r.json()["detail"])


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


def test_the_issues_six_bar_with_a_link_at_the_limit():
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
