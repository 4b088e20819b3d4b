"""The compiled core (`planner._core`) against its twins, on random and adversarial inputs: a
linkage's positions and discriminants for every example, on and off its assemblies, held at its
dead points, with NaN and infinite inputs, in and across the kernel's blocks of samples; TOPP-RA
against toppra on random paths, limits that stand still or cannot hold, singular torques; many
small systems against numpy's solve, singular, ill-conditioned and non-finite among them; a single
loop's closure, its projection onto it, each link's clearance from obstacles (exact and capped,
points, discs and polygons, links through them), travel bounds, the certified check's decisions
over a block's steps (ties and NaN among them) and a chart's lines certified among obstacles against numpy. And what
runs: the compiled core where CI requires it, and a missing one said at the service's start and
in `/healthz`, never silently."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import planner
from planner import core
from planner.errors import ConstructionError
from planner.linalg import solve_many, solve_many_reference
from planner.linkages import LINKAGE_EXAMPLES, linkage_example
from planner.linkages.circuits import all_signs
from planner.linkages.problem import model_of
from planner.loop.geometry import closure_residual, closure_residual_reference, projected_onto_closure, projected_onto_closure_reference
from planner.mechanism.report import singularity_distance, singularity_distance_reference
from planner.obstacles.clearance import (
    _half_travel,
    half_travel,
    least_bound,
    least_bound_reference,
    loose_sides,
    loose_sides_reference,
    step_summary,
    step_summary_reference,
    uncertain_steps,
    uncertain_steps_reference,
)
from planner.obstacles.model import link_clearance, link_clearance_reference
from planner.random import random_problem
from refine import _structured
from refine._timing import Spline, parameterize, parameterize_reference
from service.launch import RUN_DIR
from tests.live_server import REQUIRE_COMPILED

compiled = pytest.mark.skipif(core.compiled is None, reason="the compiled core is not built here")
pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the numpy twins on inputs off the assemblies


def _inputs(m, rng: np.random.Generator, K: int, spread: float) -> np.ndarray:
    """`K` input rows about the drawing, `spread` radians for cranks and `spread` tenths of the
    longest link for lengths (wide spreads leave the assemblies: some steps below 0)."""
    L, c = m.linkage, m.construction
    u0 = L.input_values(L.drawn[None])
    scale = np.where([i.kind == "crank" for i in L.inputs], 1.0, 0.1 * c.longest)
    return u0 + rng.normal(0.0, spread, (K, len(L.inputs))) * scale


def _same(ours, theirs, size: float) -> None:
    (X1, D1), (X2, D2) = ours, theirs
    assert np.array_equal(np.isnan(X1), np.isnan(X2)) and np.array_equal(np.isnan(D1), np.isnan(D2))
    finite = np.isfinite(X2)
    assert np.array_equal(finite, np.isfinite(X1))
    assert np.abs(X1[finite] - X2[finite]).max(initial=0.0) <= 1e-12 * size
    fd = np.isfinite(D2)
    assert np.abs(D1[fd] - D2[fd]).max(initial=0.0) <= 1e-12 * max(1.0, float(np.abs(D2[fd]).max(initial=1.0)))


@compiled
@pytest.mark.parametrize("name", sorted(LINKAGE_EXAMPLES))
@pytest.mark.parametrize("K", [1, 31, 32, 33, 1000])
def test_positions_are_the_numpy_constructions_on_and_off_the_assemblies(name, K, rng):
    m = model_of(linkage_example(name))
    c = m.construction
    U = _inputs(m, rng, K, 1.5)
    S = all_signs(len(c.signed))
    signs = S[rng.integers(0, S.shape[0], K)]
    keep = (rng.random((K, len(c.signed))) > 0.25).astype(float)
    _same(c.positions(U, signs, keep=keep), c.positions_reference(U, signs, keep=keep), c.longest)
    _same(c.positions(U), c.positions_reference(U), c.longest)  # the drawing's signs
    for flat in range(len(c.signed)):
        _same(c.positions(U, signs, flat=flat), c.positions_reference(U, signs, flat=flat), c.longest)


@compiled
@pytest.mark.parametrize("name", ["watt-ii", "crank-shaper", "excavator-arm", "scotch-yoke"])
def test_positions_propagate_nan_infinite_and_huge_inputs_as_numpy_does(name, rng):
    m = model_of(linkage_example(name))
    c = m.construction
    U = _inputs(m, rng, 64, 0.3)
    U[::5, 0] = np.nan
    U[1::7, -1] = np.inf
    U[2::9, 0] = -np.inf
    U[3::11, 0] = 1e12  # a crank's angle past the polynomials' reduction: libm's sine and cosine
    U[4::13, 0] = -0.0
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        _same(c.positions(U), c.positions_reference(U), c.longest)


@compiled
def test_positions_at_the_certified_dead_points_are_the_numpy_ones():
    m = model_of(linkage_example("jansen"))
    c, circuits = m.construction, m.circuits
    for root in circuits.roots:
        arc = next(a for a in circuits.arcs for e in (a.ends or ()) if e.root == circuits.roots.index(root))
        u = np.array([[root.value], [root.lo], [root.hi]])
        sg = np.array(arc.signs, float)
        _same(c.positions(u, sg, root.step), c.positions_reference(u, sg, root.step), c.longest)


def _random_path(rng: np.random.Generator, K: int, n: int) -> Spline:
    s = np.linspace(0.0, 1.0, K)
    freq, phase, amp = rng.uniform(1.0, 6.0, n), rng.uniform(0.0, 2 * np.pi, n), rng.uniform(0.3, 2.0, n)
    return Spline(s, amp * np.sin(freq * s[:, None] + phase))


def _torque(path, grid):
    """A torque `a sdd + b sd^2 + c` of the first coordinate's motion, with gravity-like `c`."""
    q, dq, ddq = path(grid), path(grid, 1), path(grid, 2)
    return 2.0 * dq[:, :1] + 0.3, ddq[:, :1] + dq[:, 1:2] ** 2, 0.5 * np.sin(q[:, :1])


def _kept(path, grid, t, sd, u, vmax, amax, torque=None) -> float:
    """The largest share by which a limit is passed, at both gridpoints of each stage (its constant
    path acceleration arriving and leaving)."""
    dq, ddq = path(grid, 1), path(grid, 2)
    worst = (np.abs(dq * sd[:, None]) / vmax).max() - 1.0
    x = sd * sd
    for uu in (u, np.concatenate([u[:1], u[:-1]])):
        worst = max(worst, (np.abs(ddq * x[:, None] + dq * uu[:, None]) / amax).max() - 1.0)
        if torque is not None:
            a, b, c = torque[0](path, grid)
            worst = max(worst, (np.abs(a * uu[:, None] + b * x[:, None] + c) / torque[1]).max() - 1.0)
    return worst


@compiled
@pytest.mark.parametrize("K", [3, 40, 1000])
@pytest.mark.parametrize("n", [1, 3, 7])
@pytest.mark.parametrize("with_torque", [False, True])
def test_topp_ra_times_as_toppra_does_keeping_every_limit(K, n, with_torque, rng):
    path = _random_path(rng, K, n)
    grid = path.s
    vmax, amax = rng.uniform(0.5, 3.0, n), rng.uniform(1.0, 8.0, n)
    torque = (_torque, np.array([3.0])) if with_torque and n > 1 else None
    t, sd, u = parameterize(path, grid, vmax, amax, torque)
    tr, sdr, _ = parameterize_reference(path, grid, vmax, amax, torque)
    # toppra lowers each next speed by up to 1e-4, and bounds speeds in single precision (rounded up: up to 1e-7 faster)
    assert tr[-1] * (1 - 1e-4) <= t[-1] <= tr[-1] * (1 + 1e-6)
    assert np.abs(sd - sdr).max() <= 2e-4 * sdr.max()
    assert sd[0] == 0.0 and sd[-1] == 0.0 and np.all(np.diff(t) > 0)
    assert _kept(path, grid, t, sd, u, vmax, amax, None if torque is None else (torque[0], (1 - 0.002) * torque[1])) <= 1e-12


@compiled
def test_topp_ra_where_a_coordinate_stands_still_and_where_a_limit_cannot_hold(rng):
    s = np.linspace(0.0, 1.0, 201)
    path = Spline(s, np.stack([(s - 0.5) ** 2, s], axis=1))  # the first coordinate turns back at s = 0.5
    vmax, amax = np.array([1.0, 0.5]), np.array([2.0, np.inf])
    t, sd, u = parameterize(path, s, vmax, amax)
    tr, _, _ = parameterize_reference(path, s, vmax, amax)
    assert tr[-1] * (1 - 1e-4) <= t[-1] <= tr[-1] * (1 + 1e-6)
    assert _kept(path, s, t, sd, u, vmax, amax) <= 1e-12

    def holding(p, grid):  # a constant load no torque within the limit can hold
        a, b, c = _torque(p, grid)
        return a, b, c + 10.0

    with pytest.raises(RuntimeError, match="no feasible time parameterisation: no speed at gridpoint 199 can be brought"):
        parameterize(path, s, vmax, amax, (holding, np.array([3.0])))
    with pytest.raises(RuntimeError, match="no feasible time parameterisation"):
        parameterize_reference(path, s, vmax, amax, (holding, np.array([3.0])))


@compiled
def test_topp_ra_leaves_a_singular_gridpoints_torque_unconstrained(rng):
    path = _random_path(rng, 300, 3)
    grid = path.s
    vmax, amax = np.full(3, 2.0), np.full(3, 4.0)

    def singular(p, g):
        a, b, c = _torque(p, g)
        a[100:103] = np.nan  # where the input cannot drive the mechanism
        return a, b, c

    t, sd, u = parameterize(path, grid, vmax, amax, (singular, np.array([3.0])))
    tr, _, _ = parameterize_reference(path, grid, vmax, amax, (singular, np.array([3.0])))
    assert tr[-1] * (1 - 1e-4) <= t[-1] <= tr[-1] * (1 + 1e-6)


@compiled
@pytest.mark.parametrize("K, n", [(0, 3), (1, 1), (7, 2), (1000, 15), (50, 40)])
def test_many_small_systems_are_numpys_solutions(K, n, rng):
    A = rng.normal(size=(K, n, n))
    b = rng.normal(size=(K, n))
    x = solve_many(A, b)
    ref = solve_many_reference(A, b)
    scale = np.abs(ref).max(axis=1, initial=1.0)[:, None]
    assert np.abs(x - ref).max(initial=0.0) <= 1e-9 * scale.max(initial=1.0)
    assert np.abs(np.einsum("kij,kj->ki", A, x) - b).max(initial=0.0) <= 1e-10 * max(1.0, float(np.abs(x).max(initial=1.0)))


@compiled
def test_many_small_systems_with_singular_ill_conditioned_and_non_finite_ones(rng):
    A = rng.normal(size=(6, 4, 4))
    b = rng.normal(size=(6, 4))
    A[1, 2] = A[1, 0]  # two equal rows: singular exactly
    A[2] = 0.0
    A[3, :, 3] = A[3, :, 0] + 1e-9 * rng.normal(size=4)  # ill-conditioned, not singular
    A[4, 1, 1] = np.nan
    A[5, 0, 0] = np.inf
    kept = A.copy()
    x, ref = solve_many(A, b), solve_many_reference(A, b)
    assert np.array_equal(A, kept, equal_nan=True)  # copied unless overwrite_a
    assert np.isnan(x[2]).all() and np.isnan(ref[2]).all()
    assert np.isnan(x[1]).all() or np.abs(x[1]).max() > 1e12  # rounding may leave a tiny pivot, as LAPACK's may
    for k in (0, 3):
        assert np.abs(x[k] - ref[k]).max() <= 1e-5 * np.abs(ref[k]).max()
    assert np.isnan(x[4]).all() and not np.isfinite(ref[4]).all()  # a NaN spreads to the whole solution (LAPACK's: part of it)
    assert np.abs(x[5] - ref[5]).max() <= 1e-12 * np.abs(ref[5]).max()  # an infinite pivot: its unknown 0, as LAPACK's
    with pytest.raises(ValueError, match=r"A must be \(K, n, n\) and b \(K, n\), got A \(6, 4, 4\) and b \(6, 3\)"):
        solve_many(A, b[:, :3])


@compiled
@pytest.mark.parametrize("links, knots", [(3, 3), (3, 4), (5, 100), (9, 30), (14, 12)])
def test_the_refines_null_space_step_is_numpys_and_lapacks(links, knots, rng):
    """Each knot's null space and minimum-norm closure step are numpy's QR's, and the reduced
    Newton step and its verdict on the inertia are LAPACK's banded Cholesky's, on mildly and
    strongly indefinite curvature, unshifted and shifted, for one knot up to a hundred."""
    q = _structured._hessian(knots, 1e-3)
    m = q.shape[0]
    lengths = rng.uniform(0.2, 1.0, links)
    theta = rng.uniform(-np.pi, np.pi, (m, links))
    ax, ay = -lengths * np.sin(theta), lengths * np.cos(theta)
    closure = rng.normal(0.0, 1e-3, (2, m))
    ours, numpys = _structured._null_bases(ax, ay, closure), _structured._null_bases_reference(ax, ay, closure)
    for a, b in zip(ours, numpys, strict=True):
        assert a.shape == b.shape and np.abs(a - b).max() <= 1e-12 * max(1.0, float(np.abs(b).max()))
    reduced = _structured._Reduced(q, ax, ay, closure)
    verdicts = {True: 0, False: 0}
    curvatures = [rng.normal(0.0, spread * float(np.diag(q).min()), (m, links)) for spread in (0.05, 3.0, 300.0)]
    for h in [*curvatures, np.full((m, links), -2.0 * float(np.abs(q).sum(axis=1).max()))]:  # the last: negative definite
        g = rng.normal(size=(m, links))
        for shift in (0.0, 0.5 * float(np.diag(q).max())):
            step, ref = reduced.step(h, g, shift), reduced.step_reference(h, g, shift)
            assert (step is None) == (ref is None), shift
            verdicts[step is None] += 1
            if step is not None:
                assert np.abs(step - ref).max() <= 1e-9 * np.abs(ref).max()
                lin = np.stack([np.sum(ax * step, axis=1), np.sum(ay * step, axis=1)])
                assert np.abs(lin + closure).max() <= 1e-12  # the linearised closure holds
    assert verdicts[True] and verdicts[False]  # both verdicts were compared
    ax[m // 2], ay[m // 2] = ax[m // 2, 0] * np.ones(links), ay[m // 2, 0] * np.ones(links)  # a knot of rank 1
    for null_bases in (_structured._null_bases, _structured._null_bases_reference):
        tri = null_bases(ax, ay, closure)[2]
        assert abs(tri[m // 2, 2]) <= 1e-14 * np.abs(tri).max()
    with pytest.raises(_structured._Singular, match="a knot is at a singular configuration"):
        _structured._Reduced(q, ax, ay, closure)
    shapes = rf"z \({m}, {links}, {links - 2}\), rng \({m}, {links}\), h \({m}, {links - 1}\)"
    with pytest.raises(ValueError, match=rf"reduced_step: {shapes}, g .* do not match"):
        core.compiled.reduced_step(reduced.z, reduced.range, np.zeros((m, links - 1)), np.zeros((m, links)), *reduced.bands,
                                   0.0, np.empty((m, links)))


def _single_loop(rng: np.random.Generator, n: int, K: int) -> tuple[planner.Linkage, np.ndarray]:
    p = random_problem(n, "connected", rng)
    path = planner.plan(p.lengths, p.start, p.goal).path
    rows = path[rng.integers(0, path.shape[0], K)] + rng.normal(0.0, 0.05, (K, n))  # off closure too
    return planner.Linkage(p.lengths), rows


@compiled
@pytest.mark.parametrize("n, K", [(4, 1), (6, 300), (40, 50), (2000, 3)])
def test_a_single_loops_closure_and_its_projection_are_numpys(n, K, rng):
    L, rows = _single_loop(rng, n, K)
    assert np.abs(closure_residual(L.lengths, rows) - closure_residual_reference(L.lengths, rows)).max() <= 1e-14
    ours, seen = projected_onto_closure(L.lengths, rows)
    theirs, _ = projected_onto_closure_reference(L.lengths, rows)
    assert np.abs(ours - theirs).max() <= 1e-9 and np.array_equal(ours[:, 0], rows[:, 0])  # the base stays
    assert closure_residual_reference(L.lengths, ours)[seen].max(initial=0.0) <= 1e-14


@compiled
@pytest.mark.parametrize("n, K", [(4, 1), (6, 300), (40, 50), (2000, 3)])
def test_the_distance_from_a_singular_configuration_is_numpys(n, K, rng):
    """The squares agree to rounding (the root near a singular configuration magnifies an ulp), a
    flat configuration is 0 in both, an unknown one NaN in both."""
    L, rows = _single_loop(rng, n, K)
    flat = np.zeros((1, n))
    flat[0, n // 2:] = np.pi  # every moving link parallel: singular wherever the lengths close it
    unknown = np.full((1, n), np.nan)
    rows = np.concatenate([rows, unknown, flat])
    ours, theirs = singularity_distance(L, rows), singularity_distance_reference(L, rows)
    assert ours.shape == theirs.shape == (K + 2,) and np.isnan(ours[-2]) and np.isnan(theirs[-2])
    known = np.r_[:K, K + 1]
    assert np.abs(ours[known] ** 2 - theirs[known] ** 2).max() <= 1e-14 and ours[-1] <= 1e-7 and theirs[-1] <= 1e-7


def _certify_inputs(rng: np.random.Generator, K: int, n: int) -> tuple:
    """Distances, caps and travel bounds of a block of `K` rows on a coarse grid, so that ties
    (a bound exactly 0, a distance exactly at its cap, two sides equal) are common; some caps
    infinite (exact), a NaN now and then."""
    dist = rng.integers(0, 8, (K, n)) / 8.0
    capped = np.where(rng.random((K, n)) < 0.4, np.inf, rng.integers(0, 8, (K, n)) / 8.0)
    half = rng.integers(0, 4, (K - 1, n - 1)) / 8.0
    if rng.random() < 0.2:
        dist[rng.integers(K), rng.integers(n)] = np.nan
    return dist, capped, half


@compiled
@pytest.mark.parametrize("margin", [0.0, 0.125])
def test_the_certified_checks_decisions_over_steps_are_numpys(margin, rng):
    """Which steps have a loose side, which are uncertain, the least exact and loose bounds, and
    the least bound and where: the same as the numpy twins, ties and NaN included, for steps in
    order and for a block's split steps (rows in any order, bounds by step)."""
    for _ in range(300):
        K, n = int(rng.integers(2, 14)), int(rng.integers(3, 40))
        dist, capped, half = _certify_inputs(rng, K, n)
        a, b, active = np.arange(K - 1), np.arange(1, K), np.arange(K - 1)
        if rng.random() < 0.5:  # split steps: any rows, any of the bounds
            m = int(rng.integers(1, 2 * K))
            a, b, active = rng.integers(0, K, m), rng.integers(0, K, m), rng.integers(0, K - 1, m)
        for ours, theirs in [(loose_sides(dist, capped, half, a, b, active, margin),
                              loose_sides_reference(dist, capped, half, a, b, active, margin)),
                             ((uncertain_steps(dist, half, a, b, active, margin),),
                              (uncertain_steps_reference(dist, half, a, b, active, margin),)),
                             (step_summary(dist, capped, half, margin), step_summary_reference(dist, capped, half, margin)),
                             (least_bound(dist, half, margin), least_bound_reference(dist, half, margin))]:
            assert len(ours) == len(theirs)
            for x, y in zip(ours, theirs, strict=True):
                assert np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True), (x, y)


def _obstacles_near(rng: np.random.Generator, L: planner.Linkage, rows: np.ndarray, m: int) -> planner.Obstacles:
    """Points, discs and polygons about the joints, some on the links (distance 0)."""
    joints = L.joint_positions(rows).reshape(-1, 2)
    specs = []
    for k in range(m):
        scale = float(L.lengths.mean())
        at = joints[rng.integers(joints.shape[0])] + (rng.normal(0.0, scale, 2) if k % 3 == 0 else 0.0)
        r = float(rng.uniform(0.01, 0.5) * scale)  # discs and polygons about a joint: links pass through them
        if k % 3 == 0:
            specs.append({"point": at.tolist()})
        elif k % 3 == 1:
            specs.append({"disc": {"center": at.tolist(), "radius": r}})
        else:
            angles = np.sort(rng.uniform(0.0, 2 * np.pi, 6))
            specs.append({"polygon": (at + r * np.stack([np.cos(angles), np.sin(angles)], axis=1)).tolist()})
    return planner.Obstacles.of(specs)


@compiled
@pytest.mark.parametrize("n, K, m", [(4, 20, 1), (6, 200, 8), (70, 40, 5), (1000, 4, 10)])
def test_link_clearance_is_numpys_exact_below_each_cap_and_a_bound_above(n, K, m, rng):
    L, rows = _single_loop(rng, n, K)
    obs = _obstacles_near(rng, L, rows, m)
    for cap in (np.inf, rng.uniform(0.0, 0.3, rows.shape) * L.total, 0.01 * L.total):
        d1, w1 = link_clearance(L, rows, obs, cap)
        d2, w2 = link_clearance_reference(L, rows, obs, cap)
        caps = np.broadcast_to(cap, rows.shape)
        below = (d1 < caps) | (d2 < caps)
        assert np.abs(d1 - d2)[below].max(initial=0.0) <= 1e-12 * L.total
        same = below & (np.abs(d1 - d2) <= 1e-12 * L.total)
        assert np.array_equal(w1[same & (d2 > 0)], w2[same & (d2 > 0)]) or m == 1
        assert (d1[~below] >= caps[~below]).all() and (d2[~below] >= caps[~below]).all()  # lower bounds, at least the cap
    assert (link_clearance(L, rows, obs)[0] == 0).any() or m == 1  # some links pass through an obstacle


@compiled
@pytest.mark.parametrize("n, K", [(3, 1), (6, 100), (10000, 3)])
def test_travel_bounds_are_numpys(n, K, rng):
    lengths = rng.uniform(0.1, 1.0, n)
    before, after = rng.normal(size=(K, n)), rng.normal(size=(K, n))
    assert np.array_equal(_half_travel(lengths, before, after), half_travel(np.abs(after - before) * lengths))


def test_the_compiled_core_runs_where_it_is_required():
    if not REQUIRE_COMPILED:
        pytest.skip("NBAR_REQUIRE_COMPILED is not set (.ci/run sets it)")
    assert core.CORE == "compiled", core.MISSING


@compiled
@pytest.mark.parametrize("n", [4, 6, 9, 300])
def test_a_charts_link_angles_are_numpys_for_many_rows_and_a_few(n, rng):
    from planner.loop.chart import Chart

    p = random_problem(n, "connected", rng)
    path = planner.plan(p.lengths, p.start, p.goal).path
    chart = Chart.of_links(p.lengths, np.concatenate([[0], 1 + rng.permutation(n - 1)]), float(path[0, 0]))
    d, sigma = chart.coordinates(np.concatenate([path] * 4))
    for count in (1, 2, n - 1, n, 3 * n):  # a few long rows (units inner) and many short ones (units outer)
        dd, ss = d[:count], sigma[:count]
        ours = chart.angles(dd, ss)
        with core.reference():
            theirs = chart.angles(dd, ss)
        assert np.abs(ours - theirs).max() <= 1e-12
        ours = chart.angles(dd, ss[0])  # one sign vector for every row
        with core.reference():
            theirs = chart.angles(dd, ss[0])
        assert np.abs(ours - theirs).max() <= 1e-12


def _legs_of(n: int, family: str, rng: np.random.Generator):
    """A chart of a random problem's lengths and the legs the fast route flips along, or None."""
    from planner.loop.chart import Chart
    from planner.loop.flips import EmptyFace, flip_legs
    from planner.loop.geometry import project_closure

    p = random_problem(n, family, rng)
    L = p.lengths / p.lengths.sum()
    S, G = project_closure(L, np.stack([p.start, p.goal]))
    chart = Chart.of_links(L, np.arange(n), float(S[0]))
    coords = chart.usable_coordinates(S, G)
    try:
        return None if coords is None else (chart, flip_legs(chart, coords))
    except EmptyFace:  # start and goal in different components
        return None


def _both_samplings(chart, legs, max_step: float, max_samples: int | None = None):
    """The compiled sampling of `legs` and the numpy flow's (`sample_segments` of `leg_segments`,
    the chart's angles compiled in both, so the two are equal to the bit): each `(rows, bounds,
    used)` or the error's type, text and samples used."""
    from planner.loop.flips import leg_segments, sample_legs
    from planner.loop.sampling import Sampling, sample_segments

    out = []
    for ref in (False, True):
        sampling = Sampling(max_step, max_samples)
        try:
            if ref:
                rows, bounds = sample_segments(leg_segments(chart, legs), len(legs), chart.link_lengths.size, sampling)
            else:
                rows, bounds = sample_legs(chart, legs, sampling)
            out.append((rows, bounds, sampling.used))
        except (planner.PlannerError, ValueError) as exc:
            out.append((type(exc), str(exc), sampling.used))
    return out


@compiled
@pytest.mark.parametrize("n,family", [(4, "grashof"), (6, "connected"), (6, "three_long"), (9, "near_critical"),
                                      (40, "connected"), (300, "connected")])
def test_sampling_legs_is_the_numpy_sampling_row_for_row(n, family, rng):
    compared = 0
    for _ in range(12 if n < 300 else 2):
        found = _legs_of(n, family, rng)
        if found is None:
            continue
        for max_step in (1.0, 0.3, 0.05, 0.002):
            (rows, bounds, used), (rows_ref, bounds_ref, used_ref) = _both_samplings(*found, max_step)
            assert np.array_equal(rows, rows_ref) and np.array_equal(bounds, bounds_ref) and used == used_ref
            compared += 1
    assert compared


@compiled
def test_sampling_legs_stops_at_max_samples_and_at_a_jump_as_numpy_does(rng):
    found = None
    while found is None:
        found = _legs_of(8, "connected", rng)
    chart, legs = found
    for limit in (10, 200, 1000):  # past the pilot, during the bisection, at the placement
        ours, theirs = _both_samplings(chart, legs, 0.002, limit)
        assert ours[0] is theirs[0] is planner.WorkLimitError and ours[1:] == theirs[1:]
    # a unit of length 0 between two diagonals that cross: its angle jumps by pi there, which no refinement closes
    from planner.loop.chart import Chart

    chart = Chart.of_links(np.array([0.3, 0.2, 0.0, 0.25, 0.25]), np.arange(5), 0.0)
    jump = [type(legs[0])(np.array([0.3, 0.35, 0.30, 0.25]), np.array([0.3, 0.30, 0.35, 0.25]), np.array([1, 1, -1], np.int8), ())]
    ours, theirs = _both_samplings(chart, jump, 0.05)
    assert ours[0] is theirs[0] is ConstructionError and ours[1:] == theirs[1:]
    assert "discontinuous near u = 0.4999" in ours[1]


@compiled
@pytest.mark.parametrize("n", [4, 5, 6, 12, 27])
def test_sampling_the_torus_move_is_the_numpy_sampling(n, rng):
    from planner.loop._torus import sample_torus
    from planner.loop.chart import Chart
    from planner.loop.geometry import project_closure
    from planner.loop.sampling import Sampling

    compared = 0
    for _ in range(10):
        p = random_problem(n, "three_long", rng)
        linkage = planner.Linkage(p.lengths)
        if linkage.component(p.start) != linkage.component(p.goal):
            continue
        L = p.lengths / p.lengths.sum()
        S, G = project_closure(L, np.stack([p.start, p.goal]))
        chart = Chart.of_links(L, np.arange(n), float(S[0]))
        for max_step, limit in ((0.3, None), (0.01, None), (0.01, 40)):
            out = []
            for ref in (False, True):
                sampling = Sampling(max_step, limit)
                try:
                    if ref:
                        with core.reference():
                            out.append((sample_torus(chart, linkage.topology.component_links, S, G, sampling), sampling.used))
                    else:
                        out.append((sample_torus(chart, linkage.topology.component_links, S, G, sampling), sampling.used))
                except planner.WorkLimitError as exc:
                    out.append((str(exc), sampling.used))
            (ours, used), (theirs, used_ref) = out
            assert used == used_ref
            if isinstance(theirs, str):
                assert ours == theirs
                continue
            # the same samples, to a rounding (the core's sines and arctangents are Cephes')
            assert ours.shape == theirs.shape and np.abs(ours - theirs).max() <= 1e-12
            compared += 1
    assert compared


def _legs_or_error(chart, coords):
    from planner.loop.flips import EmptyFace, flip_legs

    try:
        return [(leg.d_from, leg.d_to, leg.sigma, leg.flips) for leg in flip_legs(chart, coords)]
    except (EmptyFace, ConstructionError) as exc:
        return type(exc), str(exc)


@compiled
@pytest.mark.parametrize("n", [4, 6, 9, 30])
@pytest.mark.parametrize("margin", [0.0, 0.01])
def test_certifying_a_charts_lines_is_the_numpy_flow_line_for_line(n, margin, rng):
    """Lines short and long (certified at the first stage, the second, or not: a sample on an
    obstacle, or still uncertain), among points, discs and polygons about the lines' joints: the
    same lines certified, and the same configurations counted, as the numpy flow on the same
    angles and distances."""
    from planner.loop.chart import Chart, random_point
    from planner.obstacles._lines import LINE_SAMPLES, certify_lines, certify_lines_reference

    seen = set()
    for _ in range(40):
        L = rng.uniform(0.2, 1.0, n)
        L = L / L.sum()
        chart = Chart.of_links(L, rng.permutation(n), float(rng.uniform(-3, 3)))
        try:
            ends = [random_point(chart.unit_lengths, rng) for _ in range(6)]
        except ConstructionError:
            continue
        d_from = np.stack([d for d, _ in ends])
        sigma = np.stack([s for _, s in ends])
        step = np.stack([random_point(chart.unit_lengths, rng)[0] for _ in ends]) - d_from
        d_to = d_from + step * rng.choice([0.01, 0.05, 0.3, 1.0], size=(len(ends), 1))  # inside D: it is convex
        linkage = planner.Linkage(L)
        rows = chart.angles(np.concatenate([d_from, d_to]), np.concatenate([sigma, sigma]))
        obstacles = _obstacles_near(rng, linkage, rows, int(rng.integers(1, 5)))
        obstacles = planner.Obstacles.of(list(obstacles.items), clearance=margin)
        ours, used = certify_lines(chart, linkage, obstacles, d_from, d_to, sigma)
        theirs, counted = certify_lines_reference(chart, linkage, obstacles, d_from, d_to, sigma)
        assert np.array_equal(ours, theirs) and used == counted
        seen.update(ours.tolist())
        seen.add("second stage" if used > (LINE_SAMPLES[0] + 1) * len(ends) else "first stage")
    assert seen == {True, False, "first stage", "second stage"}


@compiled
@pytest.mark.parametrize("m", [3, 4, 6, 9, 40])
def test_the_fast_routes_points_are_flip_legs_numpy_points(m, rng):
    from planner.loop.chart import Chart, Coordinates, random_point

    seen = set()
    for trial in range(150):
        L = rng.uniform(0.05, 1.0, m)
        if trial % 3 == 0:  # long links: narrow intervals, tails that fold, faces that are empty
            L[rng.choice(m, size=min(3, m), replace=False)] *= 6.0
        L = L / L.sum()
        chart = Chart.of_links(L, rng.permutation(m), 0.3)
        try:
            (d_x, s_x), (d_g, s_g) = random_point(chart.unit_lengths, rng), random_point(chart.unit_lengths, rng)
        except ConstructionError:  # a link longer than the rest together: nothing closes
            continue
        s_x[rng.random(m - 2) < 0.1] = 0  # degenerate triangles at the ends
        coords = Coordinates(d_x, s_x, d_g, s_g)
        ours = _legs_or_error(chart, coords)
        with core.reference():
            theirs = _legs_or_error(chart, coords)
        if isinstance(theirs, tuple):
            assert ours == theirs
            seen.add(theirs[0].__name__)
            continue
        assert len(ours) == len(theirs)
        for a, b in zip(ours, theirs, strict=True):
            assert all(np.array_equal(x, y) for x, y in zip(a[:3], b[:3], strict=True)) and a[3] == b[3]
        seen.add("legs")
    assert "legs" in seen and (m == 40 or "EmptyFace" in seen)


@compiled
def test_the_path_measures_and_the_unwrapping_are_numpys(rng):
    from planner.loop.geometry import TWO_PI, largest_steps, wrap
    from planner.loop.sampling import assemble

    for n in (4, 6, 40):
        p = random_problem(n, "connected", rng)
        path = planner.plan(p.lengths, p.start, p.goal).path
        for case in range(4):
            arr = path.copy()
            if case == 1:
                arr[1:-1] += rng.normal(0.0, 1e-6, arr[1:-1].shape)  # inner rows off closure
            if case == 2:
                arr[:, 0] += rng.normal(0.0, 1e-8, arr.shape[0])  # the base moves
            start, goal = arr[0] + TWO_PI * rng.integers(-2, 3, n), arr[-1] + 1e-7 * (case == 3)
            finite, inner, ends, step, base, off_s, off_g = core.compiled.path_measures(arr, p.lengths, start, goal)
            res = closure_residual_reference(p.lengths, arr)
            assert finite
            assert inner == pytest.approx(res[1:-1].max(), rel=1e-12, abs=1e-15)
            assert ends == pytest.approx(max(res[0], res[-1]), rel=1e-12, abs=1e-15)
            assert step == largest_steps(arr).max()
            assert base == max(arr[:, 0].max() - arr[0, 0], arr[0, 0] - arr[:, 0].min())
            assert off_s == np.abs(wrap(start - arr[0])).max() and off_g == np.abs(wrap(goal - arr[-1])).max()
        arr = path.copy()
        arr[rng.integers(arr.shape[0]), rng.integers(n)] = rng.choice([np.nan, np.inf, -np.inf])
        assert core.compiled.path_measures(arr, p.lengths, arr[0], arr[-1])[0] is False
        for rows in (path, arr):  # the largest steps, NaN where numpy's maximum gives NaN
            with core.reference():
                theirs = largest_steps(rows)
            assert np.array_equal(largest_steps(rows), theirs, equal_nan=True)
        # one configuration's closure, as a row of many
        assert closure_residual(p.lengths, path[1]) == closure_residual(p.lengths, path[1:2])[0]
        # sampled rows on any branch: whole turns added at random, assembled as numpy does
        sampled = path + TWO_PI * rng.integers(-3, 4, path.shape)
        ours = sampled.copy()
        core.compiled.unwrap_rows(ours, p.start, p.goal + TWO_PI)
        with core.reference():
            theirs = assemble(p.start, p.goal + TWO_PI, sampled.copy())
        assert np.array_equal(ours, theirs)


@compiled
def test_the_references_run_in_a_reference_block_and_the_compiled_core_after_it(rng):
    L, rows = _single_loop(rng, 6, 50)
    with core.reference():
        assert core.kernels() is None
        inside = closure_residual(L.lengths, rows)
    assert core.kernels() is core.compiled
    assert np.array_equal(inside, closure_residual_reference(L.lengths, rows))


def test_nbar_core_numpy_runs_the_references_and_says_so():
    code = ("from fastapi.testclient import TestClient\n"
            "from planner import core\n"
            "from service.app import create_app\n"
            "from service.settings import Settings\n"
            "assert core.kernels() is None\n"
            "with TestClient(create_app(Settings(workers=1))) as c:\n"
            "    print(c.get('/healthz').json())\n")
    env = dict(os.environ, NBAR_CORE="numpy")
    out = subprocess.run([sys.executable, "-c", code], cwd=RUN_DIR, capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == "{'status': 'ok', 'core': 'numpy'}"
    assert "NBAR_CORE=numpy: the numpy references run" in out.stderr


def test_a_missing_compiled_core_is_said_at_start_and_in_healthz():
    code = ("import sys\n"
            "sys.modules['planner._core'] = None  # as if it was never built\n"
            "from fastapi.testclient import TestClient\n"
            "from service.app import create_app\n"
            "from service.settings import Settings\n"
            "with TestClient(create_app(Settings(workers=1))) as c:\n"
            "    print(c.get('/healthz').json())\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=RUN_DIR, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == "{'status': 'ok', 'core': 'numpy'}"
    assert "the compiled core (planner._core) is missing" in out.stderr and "the numpy references run" in out.stderr
