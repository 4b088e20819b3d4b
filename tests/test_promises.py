"""The refiner's promises checked at every dense sample, against `tests/truth.py`: the singularity
and component margins, the absolute floor on non-generic lengths, the path contract in every
answer (fallback included), the time limit over the whole call, whole turns, threads."""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import planner
import refine
from planner.examples import fig1_six_bars
from planner.random import random_configuration, random_problem
from tests import truth

#: Fig. 1's 'connected' six-bar: L0 + L1 is half the total, so flat configurations are singular.
FIG1 = fig1_six_bars()["connected"].lengths


def _plan(lengths, start, goal, max_step=0.05):
    return planner.plan(lengths, start, goal, max_step=max_step).path


def _required(lengths, given, out, opts: refine.RefineOptions) -> float:
    """The singularity distance every sample of `out` must keep, from first principles: the
    relative margin of the input's smallest distance, raised to the floor (capped by the ends'
    own distances) unless the answer says it gave the floor up."""
    s = truth.singularity_distance(lengths, given)
    relative = np.sqrt(opts.singular_margin) * s.min()  # det(J J^T) keeps the margin: the distance its root
    if "the singularity floor" in out.message and "could not be kept" in out.message:
        return relative
    return max(relative, min(opts.singular_floor, s[0], s[-1]))


def _keeps_the_margins(lengths, given, out, opts=refine.RefineOptions(), max_step=0.05) -> None:
    truth.check_path(lengths, given[0], given[-1], out.path, max_step)
    if out.status == "fallback":
        return
    s = truth.singularity_distance(lengths, out.path)
    need = _required(lengths, given, out, opts)
    assert s.min() >= need * (1 - 1e-6) - 1e-12, (out.message, s.min(), need)
    if truth.long_three(lengths) is not None:
        sign = np.sign(truth.cross_product(lengths, given[:1]))[0]
        cross = sign * truth.cross_product(lengths, out.path)
        assert cross.min() >= opts.component_margin * (sign * truth.cross_product(lengths, given)).min() * (1 - 1e-6)


def test_a_tight_singularity_margin_holds_at_every_dense_sample(rng):
    opts = refine.RefineOptions(singular_margin=0.9)
    enforced = 0
    for _ in range(8):
        p = random_problem(8, "connected", rng)
        path = _plan(p.lengths, p.start, p.goal)
        out = refine.refine(p.lengths, path, options=opts)
        _keeps_the_margins(p.lengths, path, out, opts)
        enforced += out.metrics["margins"].startswith("enforced")
        if out.status == "fallback":
            assert "margin" in out.message
    assert enforced >= 1


def test_coarse_samples_never_cross_the_singular_set(rng):
    for family in ("connected", "three_long", "uniform"):
        for _ in range(4):
            p = random_problem(6, family, rng)
            result = planner.plan(p.lengths, p.start, p.goal, max_step=1.0)
            if not result.exists:
                continue
            out = refine.refine(p.lengths, result.path, max_step=1.0, knots=5)
            _keeps_the_margins(p.lengths, result.path, out, max_step=1.0)


def test_joint_limits_and_the_margin_hold_together(six_bars):
    p = six_bars["connected"]
    path = _plan(p.lengths, p.start, p.goal)
    limited = planner.Mechanism.from_lengths(p.lengths)
    q = limited.joint_angles(path)
    limits = [[float(q[:, i].min()) - 0.02, float(q[:, i].max()) + 0.02] for i in range(p.lengths.size)]
    out = refine.refine(p.lengths, path, knots=40, joint_limits=limits)
    _keeps_the_margins(p.lengths, path, out)
    qa = limited.joint_angles(out.path)
    assert all(lo - 1e-12 <= qa[:, i].min() and qa[:, i].max() <= hi + 1e-12 for i, (lo, hi) in enumerate(limits))


def test_the_floor_moves_a_path_that_touches_the_singular_set_away_from_it(rng):
    kept = given_up = 0
    for _ in range(24):
        start, goal = random_configuration(FIG1, rng), random_configuration(FIG1, rng)
        path = _plan(FIG1, start, goal)
        if truth.singularity_distance(FIG1, path).min() > 1e-6:
            continue  # this plan does not touch the singular set (at it, rounding leaves about 2e-8)
        for knots in (3, 64):
            out = refine.refine(FIG1, path, knots=knots)
            _keeps_the_margins(FIG1, path, out)
            ends = truth.singularity_distance(FIG1, path[[0, -1]]).min()
            if out.metrics["singular_floor"] == "kept":
                kept += 1
                assert truth.singularity_distance(FIG1, out.path).min() >= min(0.03, ends) * (1 - 1e-6)
            elif out.metrics["singular_floor"] == "given up":
                given_up += 1
                assert "could not be kept" in out.message
            else:
                assert out.status == "fallback" and out.metrics["singular_floor"].startswith("not kept")
    assert kept >= 10  # the floor holds wherever these lengths allow it: most plans


def test_the_issues_fig1_path_through_the_flat_configuration():
    p = fig1_six_bars()["connected"]
    path = _plan(p.lengths, p.start, p.goal)
    assert truth.singularity_distance(p.lengths, path).min() < 1e-6  # [0, 0, pi, pi, pi, pi] on the way
    for knots in (3, 64):
        out = refine.refine(p.lengths, path, knots=knots)
        _keeps_the_margins(p.lengths, path, out)
        if out.status != "fallback":  # never det 0.0 at a sample of a refined path
            assert truth.singularity_distance(p.lengths, out.path).min() > 1e-3


@pytest.mark.parametrize("kwargs", [{"max_iter": 1}, {"time_limit_s": 1e-6}])
def test_a_fallback_meets_the_path_contract_for_a_loosely_closed_input(kwargs, six_bars, rng):
    p = six_bars["connected"]
    path = _plan(p.lengths, p.start, p.goal)
    loose = path.copy()
    loose[1:-1] += rng.normal(0.0, 4e-7, loose[1:-1].shape) * np.r_[0.0, np.ones(5)]  # the base stays put
    assert 1e-9 < truth.residuals(p.lengths, loose[1:-1]).max() <= 1e-6  # accepted as input, not as output
    out = refine.refine(p.lengths, loose, **kwargs)
    assert out.status == "fallback"
    assert "the input path is returned, projected onto closure to 1e-09 and resampled to max_step = 0.05" in out.message
    truth.check_path(p.lengths, p.start, p.goal, out.path, 0.05)
    assert out.metrics["closure_residual_max"] <= 1e-9


def test_a_fallback_of_a_closed_input_returns_it_unchanged(six_bars):
    p = six_bars["connected"]
    path = _plan(p.lengths, p.start, p.goal)
    out = refine.refine(p.lengths, path, max_iter=1, solver="ipopt")
    assert out.status == "fallback" and np.array_equal(out.path, path) and "projected" not in out.message


def test_the_time_limit_covers_sampling_and_timing():
    p = random_problem(6, "connected", np.random.default_rng(2))
    path = _plan(p.lengths, p.start, p.goal, max_step=0.002)
    limits = {"velocity": 1.0, "acceleration": 2.0}
    refine.refine(p.lengths, path, max_step=0.002, limits=limits)  # toppra imported, caches warm
    for limit in (0.05, 0.2):
        elapsed = []
        for _ in range(2):  # the better of two: a loaded machine only adds to a call's time
            began = time.perf_counter()
            out = refine.refine(p.lengths, path, max_step=0.002, limits=limits, time_limit_s=limit)
            elapsed.append(time.perf_counter() - began)
            truth.check_path(p.lengths, p.start, p.goal, out.path, 0.002)
            if out.metrics["timing"] != "topp_ra":
                assert "unit-duration times given" in out.message
        assert min(elapsed) <= 1.2 * limit + 0.2, (limit, elapsed, out.message)


@pytest.mark.parametrize("turns", [1, -7, 1000, 10**6, 10**9])
def test_whole_turns_change_nothing(turns):
    p = random_problem(6, "connected", np.random.default_rng(4))
    path = _plan(p.lengths, p.start, p.goal)
    base = refine.refine(p.lengths, path)
    shifted = path + 2 * np.pi * turns
    out = refine.refine(p.lengths, shifted)
    assert out.status == base.status == "optimal", out.message
    assert out.message == base.message
    assert out.path.shape == base.path.shape
    assert np.abs(np.angle(np.exp(1j * (out.path - base.path)))).max() < 1e-5  # equal modulo 2 pi
    truth.check_path(p.lengths, out.path[0], out.path[-1], out.path, 0.05)
    if turns <= refine._refine.MAX_TURNS_KEPT:
        assert np.array_equal(out.path[0], shifted[0]) and out.metrics["turns"] == "kept"
    else:  # past 2^16 turns, fl(2 pi k) itself is off a multiple of 2 pi by more than the tolerance
        assert out.metrics["turns"].startswith("taken off") and np.abs(out.path[0]).max() <= np.pi
        assert np.abs(out.path[0] - path[0]).max() < 1e-6  # the input's start, as precisely as the input holds it


def test_concurrent_threads_get_the_sequential_answers_and_their_own_time_limits(rng):
    problems = [random_problem(12, "connected", rng) for _ in range(4)]
    paths = [_plan(p.lengths, p.start, p.goal) for p in problems]
    for solver in ("ipopt", "structured"):
        alone = [refine.refine(p.lengths, path, knots=40, solver=solver) for p, path in zip(problems, paths, strict=True)]
        together: list = [None] * len(problems)

        def run(i: int, solver: str = solver) -> None:
            together[i] = refine.refine(problems[i].lengths, paths[i], knots=40, solver=solver)

        threads = [threading.Thread(target=run, args=(i,)) for i in range(len(problems))]
        short = threading.Thread(target=refine.refine, args=(problems[0].lengths, paths[0]),
                                 kwargs={"knots": 40, "solver": solver, "time_limit_s": 1e-4})
        for t in [*threads, short]:
            t.start()
        for t in [*threads, short]:
            t.join()
        for a, b in zip(alone, together, strict=True):
            assert b.status == a.status != "fallback", b.message
            assert np.array_equal(a.path, b.path)


def test_margins_always_checks_its_knots_and_samples(rng):
    opts = refine.RefineOptions(margins="always", tol=1e-2, singular_margin=0.99)
    for _ in range(4):
        p = random_problem(8, "connected", rng)
        path = _plan(p.lengths, p.start, p.goal)
        out = refine.refine(p.lengths, path, options=opts)
        _keeps_the_margins(p.lengths, path, out, opts)
        if out.knots is not None and out.status != "fallback":
            s = truth.singularity_distance(p.lengths, out.knots) ** 2
            assert s.min() >= 0.99 * truth.singularity_distance(p.lengths, path).min() ** 2 * (1 - 1e-6)


#: family -> the n drawn (inclusive): non-generic, near-critical and band lengths, tiny links, four-bars
FAMILY_N = {"non_generic": (5, 8), "near_critical": (4, 8), "tiny_link": (4, 8), "grashof": (4, 4),
            "non_grashof": (4, 4), "connected": (4, 10), "three_long": (4, 8), "boundary_band": (4, 7)}


@settings(max_examples=200 if os.environ.get("NBAR_FULL") else 25, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(family=st.sampled_from(sorted(FAMILY_N)), seed=st.integers(0, 2**31), knots=st.integers(3, 24),
       max_step=st.sampled_from([0.01, 0.05, 0.3, 1.0]), limited=st.booleans(),
       turns=st.sampled_from([0, 3, -(2**20), 10**9]))
def test_every_promise_holds_at_every_dense_sample(family, seed, knots, max_step, limited, turns):
    rng = np.random.default_rng(seed)
    lo, hi = FAMILY_N[family]
    try:
        p = random_problem(int(rng.integers(lo, hi + 1)), family, rng)
        planned = planner.plan(p.lengths, p.start, p.goal, max_step=max_step)
    except planner.LengthsError:  # a draw that failed, or start and goal apart on the band's far side
        assume(False)
    assume(planned.exists)
    mech = planner.Mechanism.from_lengths(p.lengths)
    q = mech.joint_angles(planned.path)
    limits = None
    if limited and np.ptp(q, axis=0).max() < np.pi:
        limits = [[float(q[:, i].min()) - 0.05, float(q[:, i].max()) + 0.05] for i in range(p.lengths.size)]
    given_path = planned.path + 2 * np.pi * turns
    out = refine.refine(p.lengths, given_path, knots=knots, max_step=max_step, joint_limits=limits)
    if abs(turns) <= refine._refine.MAX_TURNS_KEPT:
        truth.check_path(p.lengths, given_path[0], given_path[-1], out.path, max_step)
    else:  # the turns taken off: the ends as precisely as fl(2 pi k) holds them
        truth.check_path(p.lengths, out.path[0], out.path[-1], out.path, max_step)
        ends = out.path[[0, -1]] - planned.path[[0, -1]]
        assert np.abs(ends - 2 * np.pi * np.round(ends / (2 * np.pi))).max() < 5e-6  # a few ulps of 6e9
    assert out.metrics["closure_residual_max"] <= 1e-9
    if limits is not None:
        qa = mech.joint_angles(out.path)
        assert all(a - 1e-12 <= qa[:, i].min() and qa[:, i].max() <= b + 1e-12 for i, (a, b) in enumerate(limits))
    if out.status == "fallback":
        assert out.message.startswith(("fallback: ", "nothing to smooth"))
        return
    opts = refine.RefineOptions()
    d = truth.singularity_distance(p.lengths, out.path)
    slack = 1e-6 if abs(turns) <= refine._refine.MAX_TURNS_KEPT else 1e-4  # the input held to ~1e-6 rad at 6e9
    assert d.min() >= _required(p.lengths, planned.path, out, opts) * (1 - slack) - 1e-12, out.message
    if truth.long_three(p.lengths) is not None:
        sign = np.sign(truth.cross_product(p.lengths, planned.path[:1]))[0]
        need = opts.component_margin * (sign * truth.cross_product(p.lengths, planned.path)).min()
        assert (sign * truth.cross_product(p.lengths, out.path)).min() >= need * (1 - 1e-6) - 1e-12
