"""Degenerate inputs: triangles, straight chains, non-manifold lengths, vanishing partial sums.
Each gets an exact answer or a clear error, never a hang or a wrong path."""

from __future__ import annotations

import numpy as np
import pytest

import planner
from tests.truth import check_path, residuals


def _triangle(a, b, c, up=True):
    """Closed triangle: base along +x, elbow up or down."""
    cos_base = (a * a + c * c - b * b) / (2 * a * c)  # angle at the base joint between links 0 and 2
    t2 = np.pi - np.arccos(cos_base) * (1 if up else -1)
    p1 = np.array([a, 0.0])
    p2 = -c * np.array([np.cos(t2), np.sin(t2)])
    t1 = np.arctan2(*(p2 - p1)[::-1])
    return np.array([0.0, t1, t2])


def test_rigid_triangle_has_two_configurations():
    lengths = [1.0, 0.8, 0.7]
    up, down = _triangle(*lengths), _triangle(*lengths, up=False)
    assert residuals(lengths, np.array([up, down])).max() < 1e-15
    same = planner.plan(lengths, up, up)
    assert same.exists and same.path.shape[0] == 2
    check_path(lengths, up, up, same.path, 0.05)
    other = planner.plan(lengths, up, down)
    assert not other.exists and "different components" in other.reason


def test_triangle_goal_a_full_turn_away():
    lengths = [1.0, 0.8, 0.7]
    up = _triangle(*lengths)
    goal = up + np.array([0.0, 2 * np.pi, -2 * np.pi])
    res = planner.plan(lengths, up, goal)
    assert res.exists
    check_path(lengths, up, goal, res.path, 0.05)


def test_degenerate_lengths_single_straight_configuration():
    lengths = [2.0, 1.0, 1.0]
    straight = np.array([0.0, np.pi, np.pi])
    res = planner.plan(lengths, straight, straight)
    assert res.exists and res.topology.kind == "degenerate"
    check_path(lengths, straight, straight, res.path, 0.05)


@pytest.mark.parametrize("strategy", ["fast", "paper"])
def test_non_manifold_parallelogram(strategy):
    # L2 + L3 = 1/2: the branches of C-space meet at straight (singular) configurations
    lengths = np.array([1.0, 0.5, 1.0, 0.5])
    parallelogram = np.array([0.0, 1.0, np.pi, 1.0 + np.pi])
    straight = np.array([0.0, 0.0, np.pi, np.pi])
    mirrored = np.array([0.0, -1.0, np.pi, np.pi - 1.0])
    assert residuals(lengths, np.array([parallelogram, straight, mirrored])).max() < 1e-15
    for goal in (straight, -parallelogram, mirrored):
        res = planner.plan(lengths, parallelogram, goal, strategy=strategy)
        assert res.exists and res.topology.kind == "non_manifold"
        check_path(lengths, parallelogram, goal, res.path, 0.05)


@pytest.mark.parametrize("strategy", ["fast", "paper"])
def test_vanishing_partial_sum_at_start(strategy, rng):
    # link 1 folds back onto the base: joint 2 sits on joint 0 (s_2 = 0 in loop order)
    lengths = np.array([1.0, 1.0, 0.7, 0.8, 0.6])
    tri = _triangle(0.7, 0.8, 0.6)  # links 2, 3, 4 close a triangle from joint 0
    start = np.concatenate([[0.0, np.pi], tri + 0.4])
    assert residuals(lengths, start[None])[0] < 1e-15
    from planner.random import random_configuration

    for _ in range(20):
        goal = random_configuration(lengths, rng, 0.0)
        res = planner.plan(lengths, start, goal, strategy=strategy)
        assert res.exists
        check_path(lengths, start, goal, res.path, 0.05)


def test_equal_lengths_have_exact_zero_partial_sums(rng):
    from planner.random import random_configuration

    for n in (5, 6, 8, 12):
        lengths = np.ones(n)
        for _ in range(10):
            s = random_configuration(lengths, rng, 0.3)
            g = random_configuration(lengths, rng, 0.3)
            for strategy in ("fast", "paper"):
                res = planner.plan(lengths, s, g, strategy=strategy)
                check_path(lengths, s, g, res.path, 0.05)


def test_tiny_and_huge_steps(six_bars):
    p = six_bars["connected"]
    fine = planner.plan(p.lengths, p.start, p.goal, max_step=1e-3)
    coarse = planner.plan(p.lengths, p.start, p.goal, max_step=1.0)
    check_path(p.lengths, p.start, p.goal, fine.path, 1e-3)
    check_path(p.lengths, p.start, p.goal, coarse.path, 1.0)
    assert fine.path.shape[0] > 20 * coarse.path.shape[0]


def test_moves_cover_the_path_in_order(six_bars):
    p = six_bars["connected"]
    for strategy, kinds in (("fast", {"multi_accordion"}), ("paper", {"accordion", "four_bar", "special_accordion", "torus"})):
        res = planner.plan(p.lengths, p.start, p.goal, strategy=strategy)
        assert {m.kind for m in res.moves} <= kinds
        assert res.moves[0].start == 0 and res.moves[-1].end == res.path.shape[0] - 1
        for a, b in zip(res.moves, res.moves[1:], strict=False):
            assert a.end == b.start
