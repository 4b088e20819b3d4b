"""The random problem generator: exact closure, the claimed topology, seeded reproducibility."""

from __future__ import annotations

import numpy as np
import pytest

import planner
from planner import LengthsError
from planner.random import FAMILIES, random_configuration, random_lengths, random_problem
from tests.truth import long_three, residuals


@pytest.mark.parametrize("family", list(FAMILIES))
def test_families(family, rng):
    for _ in range(30):
        n = 4 if family in ("grashof", "non_grashof") else int(rng.integers(FAMILIES[family][0], 50))
        p = random_problem(n, family, rng)
        assert p.lengths.shape == p.start.shape == p.goal.shape == (n,)
        assert residuals(p.lengths, np.array([p.start, p.goal])).max() < 1e-13
        assert p.start[0] == p.goal[0]
        three = long_three(p.lengths)
        if family in ("three_long", "grashof"):
            assert three is not None
        if family in ("connected", "non_grashof", "equal", "log_uniform"):
            assert three is None
        if family == "near_critical":
            srt = np.sort(p.lengths / p.lengths.sum())[::-1]
            assert 1e-5 * 0.999 <= abs(srt[1] + srt[2] - 0.5) <= 1e-3 * 1.001


def test_sampler_scales_and_closes_at_10000_links(rng):
    lengths = random_lengths(10_000, "connected", rng)
    theta = random_configuration(lengths, rng, 1.0)
    assert theta[0] == pytest.approx(1.0)
    assert residuals(lengths, theta[None])[0] < 1e-12


def test_seeded_reproducibility():
    a = random_problem(20, "uniform", np.random.default_rng(3))
    b = random_problem(20, "uniform", np.random.default_rng(3))
    assert np.array_equal(a.start, b.start) and np.array_equal(a.lengths, b.lengths)


def test_bad_family_and_size():
    rng = np.random.default_rng(0)
    with pytest.raises(LengthsError, match=r"`family` must be one of"):
        random_lengths(5, "spiral", rng)
    with pytest.raises(LengthsError, match=r"`n` = 6 does not fit family 'grashof': it needs n >= 4 \(four-bars: n = 4\)"):
        random_lengths(6, "grashof", rng)
    with pytest.raises(LengthsError, match=r"admit no configuration"):
        random_configuration([5.0, 1.0, 1.0], rng)


def test_both_components_are_sampled(rng):
    lengths = random_lengths(12, "three_long", rng)
    comps = {planner.component(lengths, random_configuration(lengths, rng)) for _ in range(40)}
    assert comps == {-1, 1}
