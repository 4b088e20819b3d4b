"""Refiner benchmark: the structured solver, Ipopt on the margin-free NLP, the default ("auto")
and today's formulation before them (Ipopt with margin rows at every knot) on the same
problems in one run.

For each links x knots case: 3 seeded random problems (connected, or three long links), the
fast planner's path refined with default options but the solver; medians over the problems of
the whole call's seconds (`metrics["seconds"]`: build, solve, dense sampling, timing), of the
iterations, and of the objective relative to Ipopt's margin-free optimum (1 = the same optimum;
below 1 is smoother). "fallbacks" counts problems that fell back to the input path; the target
column checks the default solver's median against the issue's target. "numpy reference s" is the
default solver's call on the compiled core's numpy twins (`planner.core.reference()`), same run.
Run: `python -m bench.refine` (`--quick` for the reduced table CI runs).
"""

from __future__ import annotations

import statistics

import numpy as np

import planner
import refine
from bench._cli import run_bench
from bench._table import header, row
from planner import core
from planner.random import random_problem

#: (n, knots, family, target seconds of the default solver or None)
CASES = [(6, 100, "connected", 0.01), (20, 64, "connected", None), (100, 100, "connected", 0.3),
         (100, 100, "three_long", 0.3), (1000, 50, "connected", 1.5), (1000, 200, "connected", 6.0),
         (10000, 20, "connected", None)]
QUICK = [(6, 100, "connected", None), (20, 64, "connected", None), (100, 50, "three_long", None)]
#: label -> options; "today" is the formulation before the structured solver
CONFIGS = {
    "auto (default)": refine.RefineOptions(),
    "structured": refine.RefineOptions(solver="structured"),
    "ipopt": refine.RefineOptions(solver="ipopt"),
    "today: ipopt, margins at every knot": refine.RefineOptions(solver="ipopt", margins="always"),
}
PROBLEMS = 3
TIME_LIMIT_S = 120.0


def _paths(n: int, family: str) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(1000 + n)
    out = []
    while len(out) < PROBLEMS:
        p = random_problem(n, family, rng)
        res = planner.plan(p.lengths, p.start, p.goal)
        if res.path is not None:
            out.append((p.lengths, res.path))
    return out


def run(cases) -> list[dict]:
    rows = []
    for n, knots, family, target in cases:
        paths = _paths(n, family)
        results = {}
        for label, options in CONFIGS.items():
            opts = options.replace(knots=knots, time_limit_s=TIME_LIMIT_S)
            refine.refine(paths[0][0], paths[0][1], options=opts)  # the first call builds what it needs
            results[label] = [refine.refine(lengths, path, options=opts) for lengths, path in paths]
        numpy_seconds = float("nan")
        if core.kernels() is not None:
            opts = CONFIGS["auto (default)"].replace(knots=knots, time_limit_s=TIME_LIMIT_S)
            with core.reference():
                numpy_seconds = statistics.median(refine.refine(lengths, path, options=opts).metrics["seconds"]
                                                  for lengths, path in paths)
        reference = [r.metrics.get("objective", np.nan) for r in results["ipopt"]]
        for label, outs in results.items():
            seconds = statistics.median(o.metrics["seconds"] for o in outs)
            ratio = statistics.median(o.metrics.get("objective", np.nan) / f for o, f in zip(outs, reference))
            rows.append({
                "case": f"{n} x {knots}" + (" (three long)" if family == "three_long" else ""), "solver": label,
                "seconds": seconds, "numpy": numpy_seconds if label == "auto (default)" else float("nan"),
                "iterations": statistics.median(o.metrics["iterations"] for o in outs),
                "objective": ratio, "fallbacks": sum(o.status == refine.Status.FALLBACK for o in outs),
                "closure": max(o.metrics["closure_residual_max"] for o in outs),
                "used": ", ".join(sorted({o.metrics["solver"] for o in outs})),
                "target": "" if target is None or label != "auto (default)" else
                f"<= {target:g} s: {'met' if seconds <= target and not any(o.status == 'fallback' for o in outs) else 'MISSED'}",
            })
    return rows


def table(rows: list[dict]) -> str:
    lines = [header("links x knots", "solver", f"median s (whole call, {core.CORE} core)", "numpy reference s",
                    "median iterations", "objective / ipopt's", "fallbacks", "closure max", "solver that answered", "target")]
    for r in rows:
        lines.append(row(r["case"], r["solver"], f"{r['seconds']:.3g}", "" if np.isnan(r["numpy"]) else f"{r['numpy']:.3g}",
                         f"{r['iterations']:g}", f"{r['objective']:.9f}",
                         f"{r['fallbacks']}/{PROBLEMS}", f"{r['closure']:.1e}", r["used"], r["target"]))
    return "\n".join(lines)


def main() -> None:
    run_bench(__doc__, run, table, CASES, QUICK, "reduced table (small n)")


if __name__ == "__main__":
    main()
