"""Linkage motion benchmark, in one run (linkages.md section 5): the velocity analysis, the timing
and the inverse dynamics of one-input linkages along planned paths, against toppra's own
constraint classes on the same paths.

Each example is given seeded mass properties and gravity, and planned from its drawing to its
input turned by 2.5 rad (a crank) with `max_step` set so that the path has about `K` samples.
Columns: the path in its own length with its exact rates (`planner.linkages.arclength`); nbar's
TOPP-RA under velocity and acceleration limits (`refine.time_linkage`: the plan's own
samples, exact derivatives, its core's TOPP-RA) against toppra as its users call it on the same samples (a cubic
spline through them, `JointVelocityConstraint` and `JointAccelerationConstraint`, the same
gridpoints), with both traversal times; the timing with the inputs' torque limited to half of the
free motion's peak as well (nbar's second-order constraint from the virtual-power coefficients);
the inverse dynamics with every pin's reaction. Median of the repetitions.

Refine of two and three inputs (the two-cylinder arm and the excavator arm, each cylinder driven
straight from its drawn length by a few tenths): nbar's transcription (`refine.smooth_inputs`:
the inputs at the knots, the joints by the constructions), its first call (building the NLP) and
a second (built), the whole refinement with dense samples and timing, against the reference
natural-coordinate NLP handed to Ipopt without that structure (`refine.natural_smooth`: every
point a variable, every step's equations as rows; built and solved), and how far apart their
knots are.
Run: `python -m bench.linkage_motion` (`--quick` for the reduced tables CI runs).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from bench._cli import run_bench
from bench._table import header, row
from planner import core
from planner.linkages import linkage_example
from planner.linkages.arclength import path_rates
from planner.linkages.dynamics import inverse_dynamics, torque_coefficients
from planner.linkages.problem import LinkageProblem
from refine import natural_smooth, smooth_inputs, time_linkage

#: (example, samples K, repetitions)
MOTIONS = [("four-bar", 1000, 5), ("slider-crank", 1000, 5), ("watt-ii", 1000, 5), ("stephenson-iii", 1000, 5),
           ("jansen", 1000, 5), ("klann", 1000, 5)]
QUICK_MOTIONS = [("watt-ii", 300, 1)]
#: (example, each input's goal as a factor of its drawn value, knots, repetitions)
REFINES = [("two-cylinder-arm", (1.2, 0.9), 64, 3), ("two-cylinder-arm", (1.2, 0.9), 100, 3),
           ("excavator-arm", (1.2, 0.85, 1.15), 64, 3), ("excavator-arm", (1.2, 0.85, 1.15), 100, 3)]
QUICK_REFINES = [("excavator-arm", (1.2, 0.85, 1.15), 32, 1)]
CASES = {"motions": MOTIONS, "refines": REFINES}
QUICK = {"motions": QUICK_MOTIONS, "refines": QUICK_REFINES}


def _median(fn, repeats: int):
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def _problem(name: str, rng: np.random.Generator) -> LinkageProblem:
    m = linkage_example(name)
    drawn = LinkageProblem.of({"mechanism": m})
    masses = {lk.name: {"mass": float(rng.uniform(0.5, 2.0)), "com": [0.5, float(rng.uniform(-0.1, 0.1))],
                        "inertia": float(rng.uniform(0.01, 0.1))} for lk in drawn.linkage.links
              if len(drawn.linkage.fixed(lk)) >= 2}
    m.update(inertia=masses, gravity=[0.0, -9.81])
    goal = drawn.drawn.u + 2.5
    return LinkageProblem.of({"mechanism": m, "goal": {"joints": {drawn.linkage.inputs[0].name: goal}}})


def _plan(problem: LinkageProblem, K: int):
    step = 0.05
    for _ in range(6):  # size max_step to about K samples
        res = problem.plan(step)
        if abs(res.path.shape[0] - K) < 0.1 * K:
            break
        step *= res.path.shape[0] / K
    return res


def _toppra(rates, vmax: np.ndarray, amax: np.ndarray) -> float:
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    path = toppra.SplineInterpolator(rates.s, rates.Q)
    cons = [constraint.JointVelocityConstraint(np.stack([-vmax, vmax], axis=1)),
            constraint.JointAccelerationConstraint(np.stack([-amax, amax], axis=1))]
    instance = algo.TOPPRA(cons, path, gridpoints=rates.s)
    sdd, sd, *_ = instance.compute_parameterization(0.0, 0.0)
    return float((2.0 * np.diff(rates.s) / np.maximum(sd[1:] + sd[:-1], 1e-300)).sum())


def run(cases: dict) -> list[dict]:
    rng = np.random.default_rng(5)
    out = []
    warm = path_rates(*_warm())
    time_linkage(warm, np.ones(4), np.ones(4))
    _toppra(warm, np.ones(4), np.ones(4))  # imports toppra outside the clock
    for name, K, repeats in cases["motions"]:
        problem = _problem(name, rng)
        c = problem.construction
        res = _plan(problem, K)
        a, B = len(problem.linkage.inputs), len(problem.linkage.links)
        args = (c, res.path[:, :a], res.signs, res.path, res.points)
        t_rates, rates = _median(lambda: path_rates(*args), repeats)
        n = res.path.shape[1]
        vmax, amax = np.full(n, 2.0), np.full(n, 4.0)
        t_ours, timed = _median(lambda: time_linkage(rates, vmax, amax), repeats)
        t_toppra, toppra_T = _median(lambda: _toppra(rates, vmax, amax), repeats)
        inertia = problem.inertia
        assert inertia is not None

        def dynamics(timing):
            acc = rates.dX[1] * timing.sdd[:, None, None] + rates.ddX[1] * (timing.sd ** 2)[:, None, None]
            alpha = rates.dQ[1][:, a:a + B] * timing.sdd[:, None] + rates.ddQ[1][:, a:a + B] * (timing.sd ** 2)[:, None]
            return inverse_dynamics(c, inertia, res.path[:, :a], res.signs, res.points, acc, alpha, timing.velocities[:, :a])

        t_dyn, dyn = _median(lambda: dynamics(timed), repeats)

        def coefficients():
            cf = torque_coefficients(c, inertia, res.path[:, :a], res.signs, rates.X, rates.dX[1], rates.ddX[1],
                                     rates.dQ[1][:, a:a + B], rates.ddQ[1][:, a:a + B])
            return tuple(np.stack([x, x]) for x in cf)

        # half the free motion's peak, but at least 1.5 times what holding the mechanism against gravity takes
        limit = np.maximum(0.5 * np.nanmax(np.abs(dyn.forces), axis=0), 1.5 * np.nanmax(np.abs(coefficients()[2][0]), axis=0))

        def torque_timed():
            return time_linkage(rates, vmax, amax, (coefficients(), limit))

        t_torque, held = _median(torque_timed, repeats)
        out.append({"name": name, "K": res.path.shape[0], "rates": t_rates, "ours": t_ours, "toppra": t_toppra,
                    "T": timed.times[-1], "T_toppra": toppra_T, "torque": t_torque, "T_torque": held.times[-1],
                    "dynamics": t_dyn, "pins": len(dyn.pins)})
    return out


def refines(cases: dict) -> list[dict]:
    import refine

    out = []
    for name, factors, knots, repeats in cases["refines"]:
        m = linkage_example(name)
        p0 = LinkageProblem.of({"mechanism": m})
        names = [i.name for i in p0.linkage.inputs]
        goal = dict(zip(names, (np.array(p0.drawn.values) * np.array(factors)).tolist()))
        problem = LinkageProblem.of({"mechanism": m, "goal": {"joints": goal}})
        res = problem.plan(0.05)
        c, a = problem.construction, len(names)
        args = (c, res.path[:, :a], res.path, res.signs[0], knots, 0.05)
        t = time.perf_counter()
        first = smooth_inputs(*args, time.perf_counter() + 60)
        t_first = time.perf_counter() - t
        t_solve, again = _median(lambda: smooth_inputs(*args, time.perf_counter() + 60), repeats)
        limits, _ = problem.refine_limits({"velocity": dict.fromkeys(names, 0.1), "acceleration": 0.5})
        t_refine, whole = _median(lambda: refine.refine_linkage(c, res, limits, knots=knots, max_step=0.05), repeats)
        t_natural, natural = _median(lambda: natural_smooth(c, res.path[:, :a], res.path, res.signs[0], knots), 1)
        closure = max(float(np.abs(np.hypot(*(whole.points[:, c.linkage.index(lk.joints[1])]
                                               - whole.points[:, c.linkage.index(lk.joints[0])]).T)
                                      - np.hypot(*(c.drawn_points[c.linkage.index(lk.joints[1])]
                                                   - c.drawn_points[c.linkage.index(lk.joints[0])]))).max())
                      for lk in c.linkage.links) / c.longest
        out.append({"name": name, "inputs": a, "knots": knots, "status": again.status, "first": t_first, "solve": t_solve,
                    "refine": t_refine, "samples": whole.path.shape[0], "closure": closure, "natural": t_natural,
                    "natural_status": natural[1], "apart": float(np.abs(natural[0] - first.knots).max() / c.longest)})
    return out


def _warm():
    problem = LinkageProblem.of({"mechanism": linkage_example("four-bar"), "goal": {"joints": {"crank": 1.0}}})
    res = problem.plan(0.2)
    return problem.construction, res.path[:, :1], res.signs, res.path, res.points


def table(both) -> str:
    results, smoothed = both
    lines = ["Linkage motion: one input, seeded masses and gravity; times in ms (median); T: traversal seconds", "",
             header("example", "samples", "rates ms", f"timing ms ({core.CORE} core)", "toppra ms", "toppra / timing", "T", "T toppra",
                    "torque-limited ms", "T torque-limited", "dynamics ms", "pins")]
    for r in results:
        lines.append(row(r["name"], r["K"], f"{1e3 * r['rates']:.2f}", f"{1e3 * r['ours']:.2f}",
                         f"{1e3 * r['toppra']:.2f}", f"{r['toppra'] / r['ours']:.1f}", f"{r['T']:.4f}",
                         f"{r['T_toppra']:.4f}", f"{1e3 * r['torque']:.2f}", f"{r['T_torque']:.4f}",
                         f"{1e3 * r['dynamics']:.2f}", r["pins"]))
    lines += ["", "Refine of two or more inputs: smoothing, then dense exact samples and timing; the natural-coordinate "
              "reference handed to Ipopt (built and solved); times in ms", "",
              header("example", "inputs", "knots", "Ipopt", "first call ms", "solve ms", "refine ms", "samples",
                     "closure / size", "natural ms", "natural Ipopt", "natural / solve", "knots apart / size")]
    for r in smoothed:
        lines.append(row(r["name"], r["inputs"], r["knots"], r["status"], f"{1e3 * r['first']:.0f}", f"{1e3 * r['solve']:.1f}",
                         f"{1e3 * r['refine']:.1f}", r["samples"], f"{r['closure']:.1e}", f"{1e3 * r['natural']:.0f}",
                         r["natural_status"], f"{r['natural'] / r['solve']:.1f}", f"{r['apart']:.1e}"))
    return "\n".join(lines)


if __name__ == "__main__":
    run_bench(__doc__, lambda cases: (run(cases), refines(cases)), table, CASES, QUICK,
              "reduced tables (one example each, fewer samples and knots)")
