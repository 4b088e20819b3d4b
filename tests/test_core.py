"""The compiled core (`planner._core`) against its numpy twins, on random and adversarial inputs:
a linkage's positions and discriminants for every example, on and off its assemblies, held at its
dead points, with NaN and infinite inputs, in and across the kernel's blocks of samples. And what
runs: the compiled core where CI requires it, and a missing one said at the service's start and in
`/healthz`, never silently."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from planner import core
from planner.linkages import LINKAGE_EXAMPLES, linkage_example
from planner.linkages.circuits import all_signs
from planner.linkages.problem import model_of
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


def test_the_compiled_core_runs_where_it_is_required():
    if not REQUIRE_COMPILED:
        pytest.skip("NBAR_REQUIRE_COMPILED is not set (.ci/run sets it)")
    assert core.CORE == "compiled", core.MISSING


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
