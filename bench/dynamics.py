"""Dynamics benchmark, in one run: the closed chain's inverse dynamics (`planner.dynamics`) by
size, and the torque-limited timing against toppra's own torque constraint on the same paths.

Inverse dynamics: seeded connected chains of `n` links with unit masses, gravity and `n - 3`
motors, `K` closed samples with closure-consistent rates and accelerations; the median time of
`inverse_dynamics` over the repetitions, per sample, and against the floor of computing cos and
sin of the `(K, n)` angles in the same run.

Timing: refined, unit-mass chains in a horizontal plane, torque limits at half the free
motion's peak; TOPP-RA with nbar's constraint (`refine.time_optimal`: the coefficients from three
vectorised inverse-dynamics calls) against toppra's `JointTorqueConstraint`, which calls an
inverse-dynamics function once per gridpoint and coefficient (here `inverse_dynamics` on one
sample), on the same path, grid and limits: seconds of each and the traversal times.
Run: `python -m bench.dynamics` (`--quick` for the reduced tables CI runs).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

import planner
import refine
from bench._cli import run_bench
from bench._table import header, row
from planner.dynamics import Inertia, inverse_dynamics
from planner.random import random_configuration, random_lengths

# inverse dynamics: (n, K samples, repetitions); timing: (n, knots)
SIZES = [(4, 1000, 20), (6, 1000, 20), (20, 1000, 10), (100, 1000, 5), (1000, 1000, 3)]
QUICK_SIZES = [(6, 1000, 5), (100, 1000, 2)]
TIMINGS = [(4, 40), (6, 60), (20, 40)]
QUICK_TIMINGS = [(6, 30)]
CASES = {"sizes": SIZES, "timings": TIMINGS}
QUICK = {"sizes": QUICK_SIZES, "timings": QUICK_TIMINGS}


def _inertia(n: int, gravity: object = (0.0, -9.81)) -> Inertia:
    return Inertia.of([{"mass": 1.0, "com": [0.5, 0.0], "inertia": 0.1}] * n, gravity=gravity)


def _samples(lengths: np.ndarray, count: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """`count` closed configurations `(K, n)` with rates and accelerations that keep them closed
    (least-norm corrections of random ones onto the closure's velocity and acceleration rows)."""
    th = np.stack([random_configuration(lengths, rng) for _ in range(min(count, 50))])
    th = th[np.arange(count) % th.shape[0]]
    u = np.stack([np.cos(th), np.sin(th)], axis=-1)
    w = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    J = (lengths[None, 1:, None] * w[:, 1:]).transpose(0, 2, 1)  # (K, 2, n-1)
    pinv = np.linalg.pinv(J)
    free = rng.normal(size=(count, lengths.size - 1))
    qd = free - (pinv @ (J @ free[..., None]))[..., 0]
    bias = np.einsum("kjx,kj->kx", lengths[None, 1:, None] * u[:, 1:], qd * qd)
    free = rng.normal(size=(count, lengths.size - 1))
    qdd = free - (pinv @ (J @ free[..., None] - bias[..., None]))[..., 0]
    pad = np.zeros((count, 1))
    return th, np.hstack([pad, qd]), np.hstack([pad, qdd])


def run_sizes(cases: list) -> list[dict]:
    out = []
    for n, K, reps in cases:
        rng = np.random.default_rng(3000 + n)
        lengths = random_lengths(n, "connected", rng)
        th, qd, qdd = _samples(lengths, K, rng)
        linkage, inertia, actuated = planner.Linkage(lengths), _inertia(n), list(range(1, n - 2))
        times, floors = [], []
        for _ in range(reps):
            began = time.perf_counter()
            np.cos(th), np.sin(th)
            floors.append(time.perf_counter() - began)
            began = time.perf_counter()
            inverse_dynamics(linkage, inertia, th, qd, qdd, actuated)
            times.append(time.perf_counter() - began)
        med = statistics.median(times)
        out.append({"n": n, "K": K, "ms": med * 1e3, "us_per_sample": med / K * 1e6,
                    "floor": med / statistics.median(floors)})
    return out


def _toppra_reference(path: np.ndarray, vmax: float, amax: float, torque_of, limit: np.ndarray) -> tuple[float, float]:
    """Seconds and traversal time of toppra's own JointTorqueConstraint on the same grid."""
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint


    q = planner.joint_angles(path)
    s = refine.arc_length(path)
    s = s / s[-1]
    geometric = toppra.SplineInterpolator(s, q)
    n = q.shape[1]

    def inv_dyn(qq, qd, qdd):  # one gridpoint: the actuated torques, padded to the path's dof
        tau = torque_of(qq[None], qd[None], qdd[None])[0]
        out = np.zeros(n)
        out[: tau.size] = np.nan_to_num(tau)
        return out

    lim = np.full((n, 2), [-1e9, 1e9])
    lim[: limit.size] = np.stack([-limit, limit], axis=1)
    constraints = [constraint.JointVelocityConstraint(np.tile([-vmax, vmax], (n, 1))),
                   constraint.JointAccelerationConstraint(np.tile([-amax, amax], (n, 1))),
                   constraint.JointTorqueConstraint(inv_dyn, lim, np.zeros(n),
                                                    discretization_scheme=constraint.DiscretizationType.Interpolation)]
    began = time.perf_counter()
    instance = algo.TOPPRA(constraints, geometric, gridpoints=s)
    sdd, sd, *_ = instance.compute_parameterization(0.0, 0.0)
    seconds = time.perf_counter() - began
    sd = np.maximum(sd, 0.0)
    duration = float(np.sum(2.0 * np.diff(s) / np.maximum(sd[:-1] + sd[1:], 1e-300)))
    return seconds, duration


def run_timings(cases: list) -> list[dict]:

    out = []
    for n, knots in cases:
        rng = np.random.default_rng(4000 + n)
        lengths = random_lengths(n, "connected", rng)
        start = random_configuration(lengths, rng)
        goal = random_configuration(lengths, rng, float(start[0]))
        planned = planner.plan(lengths, start, goal)
        inertia, actuated = _inertia(n, None), list(range(1, n - 2))
        vmax, amax = 2.0, 8.0
        free = refine.refine(lengths, planned.path, knots=knots, limits={"velocity": vmax, "acceleration": amax},
                             inertia=inertia, actuated=actuated)
        limit = 0.5 * np.nanmax(np.abs(free.dynamics.torques), axis=0)
        path = refine.denser(lengths / lengths.sum(), free.path)
        torque_of = refine.torque_of_joints(planner.Linkage(lengths), inertia, actuated, float(path[0, 0]))
        vm, am = np.full(n, vmax), np.full(n, amax)
        refine.time_optimal(path, vm, am, (torque_of, limit))  # toppra imported, caches warm
        began = time.perf_counter()
        t, _, _ = refine.time_optimal(path, vm, am, (torque_of, limit))
        ours = time.perf_counter() - began
        theirs, duration = _toppra_reference(path, vmax, amax, torque_of, limit)
        out.append({"n": n, "samples": path.shape[0], "ours": ours, "theirs": theirs, "duration": float(t[-1]),
                    "their_duration": duration})
    return out


def run(cases: dict) -> dict:
    return {"sizes": run_sizes(cases["sizes"]), "timings": run_timings(cases["timings"])}


def table(results: dict) -> str:
    lines = [header("links", "samples", "inverse dynamics, ms (median)", "us per sample", "/ cos and sin of the angles")]
    for r in results["sizes"]:
        lines.append(row(r["n"], r["K"], f"{r['ms']:.2f}", f"{r['us_per_sample']:.2f}", f"{r['floor']:.1f}"))
    lines += ["", "Torque-limited timing (TOPP-RA):", "",
              header("links", "gridpoints", "nbar's constraint, s", "toppra's JointTorqueConstraint, s", "toppra / nbar",
                     "traversal, s (nbar)", "traversal, s (toppra)")]
    for r in results["timings"]:
        lines.append(row(r["n"], r["samples"], f"{r['ours']:.3f}", f"{r['theirs']:.3f}", f"{r['theirs'] / r['ours']:.1f}",
                         f"{r['duration']:.4f}", f"{r['their_duration']:.4f}"))
    return "\n".join(lines)


if __name__ == "__main__":
    run_bench(__doc__, run, table, CASES, QUICK, "reduced tables (fewer sizes and repetitions)")
