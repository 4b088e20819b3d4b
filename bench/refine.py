"""Refiner benchmark: build and solve time, iterations, smoothness ratio and closure residual
for n links x knots, on planner paths of seeded connected problems; and what getting the NLP
costs a second request of the same shape (a cache lookup) against the first build, in one run.
Run: `python -m bench.refine` (`--quick` for the reduced table CI runs).
"""

from __future__ import annotations

import numpy as np

import planner
import refine
from bench._cli import run_bench
from bench._table import header, row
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
        first = refine.refine(p1.lengths, path1, knots=knots, time_limit_s=600)
        second = refine.refine(p2.lengths, path2, knots=knots, time_limit_s=600)
        m = first.metrics
        build = m["build_seconds"]
        rows.append({
            "n": n, "knots": knots, "status": first.status, "build": build, "solve": m["solve_seconds"],
            "iterations": m["iterations"],
            "smooth": m["smoothness_after"] / m["smoothness_before"],
            "closure": m["closure_residual_max"],
            "cached": second.metrics["build_seconds"] / build if second.metrics["cached"] else float("nan"),
            "target": "" if target is None else f"solve <= {target:g} s: {'met' if m['solve_seconds'] <= target else 'MISSED'}",
        })
    return rows


def table(rows: list[dict]) -> str:
    lines = [header("links x knots", "status", "build s", "solve s", "iterations", "smoothness after/before",
                    "closure max", "cached build / first build", "target")]
    for r in rows:
        lines.append(row(f"{r['n']} x {r['knots']}", r["status"], f"{r['build']:.3f}", f"{r['solve']:.3f}",
                         r["iterations"], f"{r['smooth']:.2e}", f"{r['closure']:.1e}", f"{r['cached']:.2%}", r["target"]))
    return "\n".join(lines)


def main() -> None:
    run_bench(__doc__, run, table, CASES, QUICK, "reduced table (small n)")


if __name__ == "__main__":
    main()
