"""Refiner benchmark: build and solve time, iterations, smoothness ratio and closure residual
for n links x knots, on planner paths of seeded connected problems; and the cost of a second
request of the same shape (cached build) against the first build, measured in the same run.
Run: `python -m bench.refine` (`--quick` for the reduced table CI runs).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import planner
import refine
from planner.random import random_problem

# (n, knots, target solve seconds or None)
CASES = [(6, 100, 0.03), (20, 64, None), (100, 100, 1.0), (1000, 50, 5.0)]
QUICK = [(6, 100, 0.03), (20, 64, None), (100, 50, None)]


def run(cases) -> list[dict]:
    rows = []
    for n, knots, target in cases:
        rng = np.random.default_rng(1000 + n)
        paths = []
        while len(paths) < 2:
            p = random_problem(n, "connected", rng)
            paths.append((p, planner.plan(p.lengths, p.start, p.goal).path))
        (p1, path1), (p2, path2) = paths
        began = time.perf_counter()
        first = refine.refine(p1.lengths, path1, knots=knots, time_limit_s=600)
        first_total = time.perf_counter() - began
        began = time.perf_counter()
        second = refine.refine(p2.lengths, path2, knots=knots, time_limit_s=600)
        second_total = time.perf_counter() - began
        m = first.metrics
        build = m["build_seconds"]
        second_setup = second_total - second.metrics["solve_seconds"]
        first_setup = first_total - m["solve_seconds"]
        rows.append({
            "n": n, "knots": knots, "status": first.status, "build": build, "solve": m["solve_seconds"],
            "iterations": m["iterations"],
            "smooth": m["smoothness_after"] / m["smoothness_before"],
            "closure": m["closure_residual_max"],
            "cached": second_setup / first_setup if second.metrics["cached"] else float("nan"),
            "target": "" if target is None else f"solve <= {target:g} s: {'met' if m['solve_seconds'] <= target else 'MISSED'}",
        })
    return rows


def table(rows: list[dict]) -> str:
    head = ("| links x knots | status | build s | solve s | iterations | smoothness after/before "
            "| closure max | 2nd request setup / 1st | target |")
    lines = [head, "|" + "---|" * 9]
    for r in rows:
        lines.append(f"| {r['n']} x {r['knots']} | {r['status']} | {r['build']:.3f} | {r['solve']:.3f} | "
                     f"{r['iterations']} | {r['smooth']:.2e} | {r['closure']:.1e} | {r['cached']:.1%} | {r['target']} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="reduced table (small n)")
    args = parser.parse_args()
    print(table(run(QUICK if args.quick else CASES)))


if __name__ == "__main__":
    main()
