"""The structured Newton solver against Ipopt on the same NLP, its linear algebra against dense
numpy, the fallbacks (structured -> Ipopt -> the input path), the margins added only where
needed, and the time limit of the whole call."""

from __future__ import annotations

import re
import time

import numpy as np
import pytest

import planner
import refine
from planner.random import random_problem
from refine import _structured
from tests import truth
from tests.truth import check_path

#: (n, knots, family) x problems each: 60 seeded problems in all
AGREEMENT = [(5, 30, "connected"), (8, 40, "connected"), (12, 24, "three_long"), (20, 30, "connected"),
             (40, 20, "connected"), (40, 20, "three_long")]
PER_CASE = 10


def _planned(n, family, rng):
    while True:
        p = random_problem(n, family, rng)
        res = planner.plan(p.lengths, p.start, p.goal)
        if res.exists:
            return p, res.path


@pytest.mark.parametrize("n, knots, family", AGREEMENT)
def test_structured_and_ipopt_reach_the_same_optimum(n, knots, family):
    rng = np.random.default_rng(100 * n + knots)
    agreed = 0
    for _ in range(PER_CASE):
        p, path = _planned(n, family, rng)
        ours = refine.refine(p.lengths, path, knots=knots, solver="structured")
        ipopt = refine.refine(p.lengths, path, knots=knots, solver="ipopt")
        for out in (ours, ipopt):
            check_path(p.lengths, p.start, p.goal, out.path, 0.05)
        if ours.metrics["solver"] == "structured" and ipopt.metrics["solver"] == "ipopt" \
                and ipopt.metrics["ipopt_status"] == "Solve_Succeeded":
            f_ours, f_ipopt = ours.metrics["objective"], ipopt.metrics["objective"]
            assert abs(f_ours - f_ipopt) <= 1e-6 * abs(f_ipopt), (f_ours, f_ipopt)
            agreed += 1
    assert agreed >= PER_CASE - 1  # both converged on (nearly) every problem


@pytest.mark.parametrize("links, knots", [(3, 9), (40, 30)])  # the dense and the banded path
def test_the_schur_complement_matches_dense_linear_algebra(links, knots, rng):
    q = _structured._hessian(knots, 1e-3)
    m = q.shape[0]
    h = rng.normal(0.0, 0.2 * float(np.diag(q).min()), (links, m))
    blocks = _structured._Blocks(q, h, 0.0)
    w = np.array([q + np.diag(row) for row in h])
    inv = np.linalg.inv(w)
    ax, ay = rng.normal(size=(links, m)), rng.normal(size=(links, m))
    expected = np.block([[np.einsum("jk,jkl,jl->kl", a, inv, b) for b in (ax, ay)] for a in (ax, ay)])
    assert np.allclose(blocks.schur(ax, ay), expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())
    g = rng.normal(size=(links, m))
    assert np.allclose(blocks.solve(g), np.einsum("jkl,jl->jk", inv, g), rtol=1e-9, atol=1e-12)
    assert blocks.negative == int((np.linalg.eigvalsh(w) < 0).sum())


@pytest.mark.parametrize("links, knots", [(3, 12), (5, 40), (9, 30)])
def test_the_null_space_step_is_the_schur_step(links, knots, rng):
    """The same KKT solution by either elimination, and the same verdict on the inertia, on
    mildly and strongly indefinite curvature, unshifted and shifted."""
    q = _structured._hessian(knots, 1e-3)
    m = q.shape[0]
    theta = rng.uniform(-np.pi, np.pi, (m, links))
    ax, ay = -np.sin(theta), np.cos(theta)  # unit lengths: a closure Jacobian of full rank
    g = rng.normal(size=(m, links))
    closure = rng.normal(0.0, 1e-3, (2, m))
    reduced = _structured._Reduced(q, ax, ay, closure)
    verdicts = {True: 0, False: 0}
    for spread in (0.05, 3.0, 300.0):
        h = rng.normal(0.0, spread * float(np.diag(q).min()), (m, links))
        for shift in (0.0, 0.5 * float(np.diag(q).max())):
            ours = reduced.step(h, g, shift)
            schur = _structured._schur_step(q, h.T, ax.T, ay.T, g.T, closure.ravel(), shift, 0.0)
            assert (ours is None) == (schur is None), (spread, shift)
            verdicts[ours is None] += 1
            if ours is not None:
                assert np.allclose(ours, schur, rtol=1e-7, atol=1e-9 * np.abs(schur).max())
                lin = np.stack([np.sum(ax * ours, axis=1), np.sum(ay * ours, axis=1)])
                assert np.allclose(lin, -closure, atol=1e-12)  # the linearised closure holds
    assert verdicts[True] and verdicts[False]  # both verdicts were tested


def test_a_failing_structured_solve_falls_back_to_ipopt(monkeypatch, six_bars):
    p = six_bars["connected"]
    path = planner.plan(p.lengths, p.start, p.goal).path

    def stalls(lengths, start, goal, init, *args, **kwargs):
        return _structured.StructuredResult(init, _structured.Outcome.STALLED, 3, np.inf, 1.0, 0)

    monkeypatch.setattr(_structured, "solve", stalls)
    out = refine.refine(p.lengths, path, solver="structured")
    assert out.status == refine.Status.OPTIMAL and out.metrics["solver"] == "ipopt"
    assert "the structured solver did not converge (stalled) after 3 iterations" in out.message
    check_path(p.lengths, p.start, p.goal, out.path, 0.05)


def test_the_coarse_start_reaches_the_same_optimum_and_a_failed_one_is_ignored(monkeypatch, six_bars):
    p = six_bars["connected"]
    path = planner.plan(p.lengths, p.start, p.goal).path
    coarse = refine.refine(p.lengths, path, knots=200, solver="structured")
    assert coarse.metrics["coarse_iterations"] > 0
    real = _structured.solve

    def coarse_stalls(lengths, start, goal, init, *args, **kwargs):
        if init.shape[0] < 198:  # the level below 200 knots (50)
            return _structured.StructuredResult(init, _structured.Outcome.STALLED, 1, np.inf, 1.0, 0)
        return real(lengths, start, goal, init, *args, **kwargs)

    monkeypatch.setattr(_structured, "solve", coarse_stalls)
    direct = refine.refine(p.lengths, path, knots=200, solver="structured")
    assert direct.metrics["solver"] == "structured" and direct.metrics["coarse_iterations"] == 1
    assert direct.metrics["structured_iterations"] > coarse.metrics["structured_iterations"] - coarse.metrics["coarse_iterations"]
    assert abs(coarse.metrics["objective"] - direct.metrics["objective"]) <= 1e-6 * direct.metrics["objective"]
    for out in (coarse, direct):
        check_path(p.lengths, p.start, p.goal, out.path, 0.05)


@pytest.mark.parametrize("solver", refine.SOLVERS)
def test_when_every_solver_fails_the_input_path_comes_back(solver, six_bars):
    p = six_bars["connected"]
    path = planner.plan(p.lengths, p.start, p.goal, strategy="paper").path
    out = refine.refine(p.lengths, path, solver=solver, max_iter=1)
    assert out.status == refine.Status.FALLBACK and "Ipopt did not converge" in out.message
    assert np.array_equal(out.path, path)


def test_margins_are_added_only_where_the_margin_free_optimum_breaks_them():
    rng = np.random.default_rng(3)
    enforced = 0
    for _ in range(8):
        p, path = _planned(8, "connected", rng)
        out = refine.refine(p.lengths, path, knots=30, options=refine.RefineOptions(singular_margin=0.9))
        check_path(p.lengths, p.start, p.goal, out.path, 0.05)
        assert out.status != refine.Status.FALLBACK, out.message
        if out.metrics["margins"].startswith("enforced"):
            enforced += 1
            assert out.metrics["solver"] == "ipopt with margins"
        else:
            assert out.metrics["margins"] == "not needed"
        # every dense sample keeps 0.9 of the input's smallest det(J J^T), from first principles
        reference = truth.singularity_distance(p.lengths, path).min() ** 2
        assert truth.singularity_distance(p.lengths, out.path).min() ** 2 >= 0.9 * reference * (1 - 1e-6)
    assert enforced >= 1  # a margin this tight is broken by some margin-free optimum


@pytest.mark.parametrize("solver", ["structured", "ipopt"])
def test_the_time_limit_bounds_the_whole_call(solver):
    rng = np.random.default_rng(11)
    # sizes whose solve takes well over the limit (structured: about 1 s at 1000 x 200)
    p, path = _planned(300 if solver == "ipopt" else 1000, "connected", rng)
    if solver == "ipopt":  # a cached transcription: the deadline stops Ipopt itself
        refine.refine(p.lengths, path, knots=60, solver="ipopt")
    limit, elapsed = 0.3, []
    for _ in range(3):  # the best of three: a loaded machine only adds to a call's time
        began = time.perf_counter()
        out = refine.refine(p.lengths, path, knots=60 if solver == "ipopt" else 200, solver=solver, time_limit_s=limit)
        elapsed.append(time.perf_counter() - began)
        assert out.status == refine.Status.FALLBACK and "time limit of 0.3 s" in out.message
        assert np.array_equal(out.path, path)
    assert min(elapsed) <= 1.2 * limit + 0.2, elapsed


def test_the_hessian_is_the_difference_matrices_product():
    for knots in (3, 4, 5, 9, 40):
        for weight in (0.0, 1e-3, 2.0):
            s = knots - 1
            eye = np.eye(knots)
            d1 = np.diff(eye, axis=0)[:, 1:-1]
            d2 = np.diff(eye, n=2, axis=0)[:, 1:-1]
            expected = 2.0 * s**3 * (d2.T @ d2) + 2.0 * weight * s * (d1.T @ d1)
            assert np.allclose(_structured._hessian(knots, weight), expected, rtol=1e-14, atol=0.0)


@pytest.mark.parametrize("links, knots", [(12, 600), (30, 300), (200, 60)])
def test_a_newton_steps_memory_is_what_step_bytes_states(links, knots):
    import tracemalloc

    p, path = _planned(links, "connected", np.random.default_rng(links))
    unit = p.lengths / p.lengths.sum()
    init = refine._refine.resample(path, knots)
    init[1:-1] = planner.project_closure(unit, init[1:-1])
    _structured._hessian.cache.shrink(0)  # Q is part of the step: build it inside the measurement
    _structured._hessian.cache.shrink(64 << 20)
    tracemalloc.start()
    try:
        _structured.solve(unit, init[0], init[-1], init[1:-1], 1e-3, 0.3, 1e-9, 2, np.inf)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    m = knots - 2
    stated = _structured.step_bytes(links - 1, m, _structured.use_reduced(links - 1, m))
    assert 0.6 * stated <= peak <= 1.4 * stated, (peak, stated)


def test_a_step_past_the_byte_cap_is_not_started_and_ipopt_answers(monkeypatch):
    p, path = _planned(12, "connected", np.random.default_rng(8))
    monkeypatch.setattr(_structured, "MAX_STEP_BYTES", 1 << 10)
    out = refine.refine(p.lengths, path, knots=40)
    assert out.status != "fallback" and out.metrics["solver"] == "ipopt"
    assert re.search(r"Newton step would hold \d+ MiB, past its cap of 0 MiB \(NBAR_REFINE_STEP_BYTES\)", out.message)
    assert out.metrics["structured_outcome"] == "too_large"


def test_caches_are_bounded_in_bytes():
    from planner.cache import BytesLRU

    cache: BytesLRU[np.ndarray] = BytesLRU(1000)
    for key in range(5):
        cache.get(key, lambda: np.zeros(40))  # 320 bytes each: three fit
    assert cache.keys() == [2, 3, 4] and cache.bytes == 960
    value, cached = cache.get(9, lambda: np.zeros(200))  # larger than the bound: made, not kept
    assert not cached and value.size == 200 and cache.keys() == [2, 3, 4]
    assert cache.get(3, lambda: np.ones(1))[1] and cache.keys() == [2, 4, 3]
    from refine import _transcription

    before = (_transcription._CACHE.size, _transcription._CACHE.entries.max_bytes)
    try:
        _transcription.set_cache_size(8, 3 << 20)  # 4 x 50 and 4 x 60 hold 1 MiB each (the floor)
        for knots in (50, 51, 52, 53):
            _transcription.get(4, knots, False, 10, 1e-9)
        assert [k[1] for k in _transcription.cached_keys()] == [51, 52, 53]
        with pytest.raises(ValueError, match="the cache's bytes must be at least 0, got -1"):
            _transcription.set_cache_size(8, -1)
    finally:
        _transcription.set_cache_size(*before)


def test_a_problem_casadi_refuses_is_a_fallback_that_says_so(monkeypatch):
    from refine import _transcription

    p, path = _planned(6, "connected", np.random.default_rng(9))
    real = _transcription.Transcription.bounds

    def crossed(self, *args, **kwargs):  # a lower row bound above its upper one: CasADi's ill-posed check
        lbg, ubg = real(self, *args, **kwargs)
        return ubg + 1.0, ubg

    monkeypatch.setattr(_transcription.Transcription, "bounds", crossed)
    out = refine.refine(p.lengths, path, solver="ipopt", knots=20)
    assert out.status == "fallback" and "CasADi refused Ipopt's problem (" in out.message
    check_path(p.lengths, p.start, p.goal, out.path, 0.05)
