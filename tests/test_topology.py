"""Topology and component against hand-computed cases and the independent table."""

from __future__ import annotations

import numpy as np
import pytest

import planner
from planner.random import FAMILIES, random_configuration, random_lengths
from tests.truth import long_three, truth_component


@pytest.mark.parametrize(
    "lengths, kind, long_links, components, dimension",
    [
        ([0.26, 0.24, 0.25, 0.09, 0.08, 0.08], "connected", (0, 2), 1, 3),
        ([0.26, 0.26, 0.25, 0.08, 0.08, 0.07], "two_components", (0, 1, 2), 2, 3),
        ([0.4, 0.2, 0.35, 0.3], "two_components", (0, 2, 3), 2, 1),  # Grashof: L1 + L4 < L2 + L3
        ([0.6, 0.25, 0.45, 0.35], "connected", (0, 2), 1, 1),  # non-Grashof
        ([1.0, 1.0, 1.0], "two_components", (0, 1, 2), 2, 0),  # a rigid triangle: two points
        ([1.0] * 8, "connected", (), 1, 5),
        ([2.0, 1.0, 1.0], "degenerate", (0, 1), 1, 0),  # L1 = 1/2; L1 + L2 > 1/2
        ([3.0, 1.0, 1.0], "empty", (0, 1), 0, None),  # L1 > 1/2
        ([1.0, 0.5, 1.0, 0.5], "non_manifold", (0, 2), 1, 1),  # parallelogram: L2 + L3 = 1/2
        ([1.0, 1.0, 1.0, 1.0], "non_manifold", (), 1, 1),  # rhombus
    ],
)
def test_known_topologies(lengths, kind, long_links, components, dimension):
    topo = planner.topology(lengths)
    assert (topo.kind, topo.long_links, topo.components, topo.dimension) == (kind, long_links, components, dimension)


def test_boundaries_use_a_relative_tolerance():
    # L2 + L3 - 1/2 = 1e-12 relative: within tolerance, reported as non-manifold and said so
    lengths = np.array([0.3, 0.25 + 5e-13, 0.25 + 5e-13, 0.2 - 1e-12]) * 7.0
    topo = planner.topology(lengths)
    assert topo.kind == "non_manifold" and "within tolerance" in topo.note
    # a margin of 1e-6 is outside it
    assert planner.topology([0.3, 0.25 + 5e-7, 0.25 + 5e-7, 0.2 - 1e-6]).kind == "two_components"
    assert planner.topology([0.3, 0.25 - 5e-7, 0.25 - 5e-7, 0.2 + 1e-6]).kind == "connected"
    assert planner.topology([0.5 - 1e-12, 0.3, 0.2 + 1e-12]).kind == "degenerate"


def test_scaling_does_not_change_topology(rng):
    for family in ("three_long", "connected", "near_critical"):
        lengths = random_lengths(9, family, rng)
        scaled, plain = planner.topology(lengths * 1e-3), planner.topology(lengths)
        assert (scaled.kind, scaled.long_links) == (plain.kind, plain.long_links)
        assert scaled.margin == pytest.approx(plain.margin, rel=1e-9, abs=1e-15)


def test_random_topologies_match_the_table(rng):
    for family in FAMILIES:
        for _ in range(40):
            n = 4 if family in ("grashof", "non_grashof") else int(rng.integers(FAMILIES[family][0], 40))
            lengths = random_lengths(n, family, rng)
            three = long_three(lengths)
            topo = planner.topology(lengths)
            assert topo.component_links == (three or ())  # whichever side of the band
            if family == "boundary_band":  # within 1e-9 of L2 + L3 = 1/2: counted as the boundary
                assert topo.kind == "non_manifold"
                continue
            assert (topo.kind == "two_components") == (three is not None)
            if three is not None:
                assert topo.long_links == three


def test_component_matches_cross_product_and_cyclic_pairs(rng):
    for _ in range(200):
        lengths = random_lengths(int(rng.integers(3, 30)), "three_long", rng)
        theta = random_configuration(lengths, rng, rng.uniform(-3, 3))
        a, b, c = long_three(lengths)
        comp = planner.component(lengths, theta)
        assert comp == truth_component(lengths, theta)
        cross = lambda p, q: np.sin(theta[q] - theta[p])  # noqa: E731
        assert np.sign(cross(b, c)) == comp and np.sign(cross(c, a)) == comp


def test_component_is_zero_when_connected(six_bars):
    p = six_bars["connected"]
    assert planner.component(p.lengths, p.start) == 0


def test_mirror_image_lies_in_the_other_component(six_bars):
    p = six_bars["two_components"]
    assert planner.component(p.lengths, p.start) == -planner.component(p.lengths, -p.start)
