"""The path contract (`planner.check_path`) against the independent validator of tests/truth.py,
and the `Linkage` value object against first-principles geometry."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

import planner
from planner.random import random_problem
from tests.truth import check_path as truth_check
from tests.truth import residuals


def _mutations(path: np.ndarray, lengths: np.ndarray) -> dict[str, tuple[np.ndarray, str]]:
    """Broken copies of a valid path, each with the message `planner.check_path` must give."""
    k = path.shape[0] // 2
    bent = path.copy()
    bent[k, 2] += 1e-4
    nan = path.copy()
    nan[k, 1] = np.nan
    base = path.copy()
    base[1:, 0] += 1e-6
    return {
        "bent": (bent, rf"`path\[{k}\]` does not close: relative closure residual .* > 1e-09"),
        "sparse": (path[[0, -1]], r"`path` jumps by .* rad between samples \d+ and \d+, more than max_step = 0.05"),
        "nan": (nan, rf"`path\[{k}\]\[1\]` is nan: angles must be finite"),
        "base": (base, r"`path\[\d+\]` does not close|the base angle `path\[:, 0\]` moves by"),
        "short": (path[:1], rf"expected `path` of shape \(K, {lengths.size}\) with K >= 2, got \(1, {lengths.size}\)"),
    }


@pytest.mark.parametrize("family, n", [("connected", 6), ("three_long", 7), ("non_grashof", 4), ("connected", 40)])
def test_check_path_agrees_with_the_independent_validator(family, n, rng):
    with_path = 0
    for _ in range(5):
        p = random_problem(n, family, rng)
        res = planner.plan(p.lengths, p.start, p.goal)
        if not res.exists:
            continue
        with_path += 1
        truth_check(p.lengths, p.start, p.goal, res.path, 0.05)
        checked = planner.check_path(p.lengths, res.path, start=p.start, goal=p.goal)
        assert np.array_equal(checked, res.path)
        for name, (broken, message) in _mutations(res.path, p.lengths).items():
            with pytest.raises(AssertionError):
                truth_check(p.lengths, p.start, p.goal, broken, 0.05)
            with pytest.raises(planner.PathError, match=message) as exc:
                planner.check_path(p.lengths, broken, start=p.start, goal=p.goal)
            assert exc.value.field == "path", name
        with pytest.raises(planner.PathError, match=r"`path` does not end at `goal`: off by"):
            planner.check_path(p.lengths, res.path, start=p.start, goal=p.start + 0.1)
    assert with_path >= 2, f"only {with_path} of 5 {family} problems had a path: the test checked too little"


def test_check_path_refuses_a_change_of_component():
    # nearly flat long links (L2 + L3 just above half), the short link on the base line: the
    # mirror image lies in the other component, less than 1 rad away, and both close exactly
    lengths = np.array([1.0, 0.53, 0.5, 0.01])
    gap = 1.01
    a1 = math.acos((gap**2 + 0.53**2 - 0.5**2) / (2 * gap * 0.53))
    p2 = np.array([gap, 0.0]) + 0.53 * np.array([math.cos(math.pi - a1), math.sin(math.pi - a1)])
    up = np.array([0.0, math.pi - a1, math.atan2(-p2[1], -p2[0]), 0.0])
    down = up + planner.wrap(-up - up)
    with pytest.raises(AssertionError, match="component sign changes"):
        truth_check(lengths, up, down, np.array([up, down]), 1.0)
    with pytest.raises(planner.PathError, match=r"`path` changes component at sample 1"):
        planner.check_path(lengths, [up, down], max_step=1.0)


def test_the_tolerances_are_the_contract():
    assert (planner.INPUT_CLOSURE_TOL, planner.PATH_CLOSURE_TOL, planner.ANGLE_TOL) == (1e-6, 1e-9, 1e-9)
    assert (planner.DEFAULT_MAX_STEP, planner.MAX_STEP_RANGE, planner.STRATEGIES) == (0.05, (1e-4, 1.0), ("fast", "paper"))


def test_linkage_is_validated_once_and_immutable(six_bars):
    p = six_bars["two_components"]
    linkage = planner.Linkage(p.lengths.tolist())
    assert linkage.n == 6 and linkage.topology == planner.topology(p.lengths) and linkage.total == pytest.approx(1.0)
    assert planner.Linkage(linkage).lengths is linkage.lengths
    with pytest.raises(AttributeError, match="immutable"):
        linkage.lengths = np.ones(6)  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        linkage.lengths[0] = 1.0
    with pytest.raises(planner.LengthsError, match=r"`lengths\[2\]` is -1.0: lengths must be positive") as exc:
        planner.Linkage([1.0, 1.0, -1.0])
    assert exc.value.field == "lengths"
    with pytest.raises(planner.LengthsError, match="admit no configuration"):
        planner.Linkage([5.0, 1.0, 1.0]).require_closable()
    assert pickle.loads(pickle.dumps(exc.value)).field == "lengths"


def test_linkage_geometry_from_first_principles(six_bars):
    p = six_bars["two_components"]
    linkage = planner.Linkage(p.lengths)
    goal = planner.project_closure(p.lengths, p.start + np.r_[0, 0, 0, 0.6, -0.4, 0.3])
    path = planner.plan(p.lengths, p.start, goal).path
    theta = p.start.tolist()
    # joint positions: walk the links from the origin
    pts = [(0.0, 0.0)]
    for length, angle in zip(p.lengths, theta, strict=False):
        pts.append((pts[-1][0] + length * math.cos(angle), pts[-1][1] + length * math.sin(angle)))
    assert np.allclose(linkage.joint_positions(theta), pts, atol=1e-15)
    assert linkage.joint_positions(path).shape == (path.shape[0], 7, 2)
    assert np.allclose(linkage.joint_positions(path)[0], pts, atol=1e-15)
    assert np.allclose(linkage.residual(path), residuals(p.lengths, path), rtol=0, atol=1e-16)
    assert linkage.components(theta) == -linkage.components(p.goal) != 0
    assert linkage.component(theta) == planner.component(p.lengths.tolist(), theta)


def test_geometric_helpers_take_lists(six_bars):
    # closure_residual and project_closure used to fail on lists (AttributeError)
    p = six_bars["connected"]
    bent = (p.start + np.r_[0, 0, 1e-4, 0, 0, 0]).tolist()
    assert float(planner.closure_residual(p.lengths.tolist(), bent)) == pytest.approx(residuals(p.lengths, [bent])[0])
    fixed = planner.project_closure(p.lengths.tolist(), bent)
    assert residuals(p.lengths, [fixed])[0] < 1e-15 and fixed[0] == bent[0]
    assert np.array_equal(planner.joint_angles([[1.0, 2.0, 4.0]]), [[-3.0, 1.0, 2.0]])


@pytest.mark.parametrize("strategy", planner.STRATEGIES)
def test_the_result_names_the_strategy_asked_for_and_typed_move_kinds(strategy, six_bars):
    p = six_bars["two_components"]
    goal = planner.project_closure(p.lengths, p.start + np.r_[0, 0, 0, 0.6, -0.4, 0.3])
    res = planner.plan(p.lengths, p.start, goal, strategy=strategy)
    assert res.strategy == strategy  # was "torus": not a strategy
    assert [m.kind for m in res.moves] == [planner.MoveKind.TORUS] and res.moves[0].kind == "torus"
    q = six_bars["connected"]
    kinds = {m.kind for m in planner.plan(q.lengths, q.start, q.goal, strategy=strategy).moves}
    assert kinds <= set(planner.MoveKind) and all(isinstance(k, planner.MoveKind) for k in kinds)
