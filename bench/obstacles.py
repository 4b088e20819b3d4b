"""Obstacles benchmark: the certified clearance check (`planner.check_clearance`) against the
plan it checks, side by side in one run, by size.

Each row takes seeded connected problems (`planner.random`), plans them (fast strategy, the
default `max_step`) and places `m` obstacles (alternately discs and pentagons, sized to the
linkage's swept box) beside the swept box, clear of every sample but within reach of the check's
travel bound, so that most distances are measured, not just bounded. Medians over the
repetitions: the plan's time, the check's, their ratio, and the samples the check added.
Run: `python -m bench.obstacles` (add `--quick` for the reduced table CI runs).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

import planner
from bench._cli import run_bench
from bench._table import header, row
from planner.random import random_problem

# (n links, m obstacles, repetitions)
CASES = [(6, 1, 50), (6, 8, 50), (20, 8, 20), (100, 10, 10), (1000, 10, 3), (10000, 10, 2)]
#: CI's reduced table.
QUICK = [(6, 8, 5), (100, 10, 2), (1000, 10, 1)]


def _obstacles(rng: np.random.Generator, joints: np.ndarray, m: int) -> list[dict]:
    """`m` obstacles beside the box the joints `(K, n + 1, 2)` sweep (0.05-0.3 of its size away)."""
    lo, hi = joints.reshape(-1, 2).min(axis=0), joints.reshape(-1, 2).max(axis=0)
    size = float((hi - lo).max())
    out: list[dict] = []
    for k in range(m):
        side = rng.integers(4)
        along = rng.uniform(lo, hi)
        gap = rng.uniform(0.05, 0.3) * size
        centre = along.copy()
        centre[side % 2] = hi[side % 2] + gap if side < 2 else lo[side % 2] - gap
        r = 0.02 * size
        if k % 2:
            out.append({"disc": {"center": centre.tolist(), "radius": r}})
        else:
            angles = np.linspace(0, 2 * np.pi, 5, endpoint=False) + rng.uniform(0, 1)
            out.append({"polygon": (centre + r * np.stack([np.cos(angles), np.sin(angles)], axis=1)).tolist()})
    return out


def run(cases: list) -> list[dict]:
    rng = np.random.default_rng(2026)
    results = []
    for n, m, reps in cases:
        plans, checks, added, ratios = [], [], [], []
        for _ in range(20 * reps):
            if len(plans) == reps:
                break
            p = random_problem(n, "connected", rng)
            began = time.perf_counter()
            path = planner.plan(p.lengths, p.start, p.goal).path
            plan_s = time.perf_counter() - began
            specs = _obstacles(rng, planner.Linkage(p.lengths).joint_positions(path), m)
            began = time.perf_counter()
            try:
                c = planner.check_clearance(p.lengths, path, specs)
            except planner.CollisionError:
                continue  # an obstacle the travel bound cannot clear: draw another problem
            check_s = time.perf_counter() - began
            plans.append(plan_s)
            checks.append(check_s)
            ratios.append(check_s / plan_s)
            added.append(c.added)
        if len(plans) < reps:
            raise RuntimeError(f"{n} links, {m} obstacles: only {len(plans)} of {20 * reps} problems were certified clear")
        results.append({"n": n, "m": m, "reps": reps, "plan": statistics.median(plans), "check": statistics.median(checks),
                        "ratio": statistics.median(ratios), "added": statistics.median(added)})
    return results


def table(results: list[dict]) -> str:
    lines = [header("links", "obstacles", "problems", "plan, ms (median)", "check, ms (median)", "check / plan (median)",
                    "samples added (median)")]
    for r in results:
        lines.append(row(r["n"], r["m"], r["reps"], f"{r['plan'] * 1e3:.2f}", f"{r['check'] * 1e3:.2f}", f"{r['ratio']:.2f}",
                         f"{r['added']:.0f}"))
    return "\n".join(lines)


if __name__ == "__main__":
    run_bench(__doc__, run, table, CASES, QUICK, "reduced table (n <= 1000, fewer problems)")
