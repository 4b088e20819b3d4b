"""Planner benchmark: median plan time, samples against the fewest, segments, and the ratio
of plan time to the floor.

The floor is the time to evaluate cos and sin of an array the size of the output (K x n),
measured in the same run, so the ratio is comparable across machines. `samples / fewest` is the
median of `stats["samples"] / stats["samples_min"]` (the fewest samples any sampling of the
same moves could have with steps of at most `max_step`). "numpy reference ms" is the same
problems planned on the compiled core's numpy twins (`planner.core.reference()`), in the same run.
Run: `python -m bench.plan` (add `--quick` for the reduced table CI runs).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

import planner
from bench._cli import run_bench
from bench._floor import trig_floor
from bench._table import header, row
from planner import core
from planner.random import random_problem

# (n, class, strategy, repetitions, target seconds or None)
CASES = [
    (6, "three_long", "fast", 200, 2e-4),
    (6, "connected", "fast", 200, 2e-4),
    (6, "connected", "paper", 30, 1e-3),
    (100, "three_long", "fast", 10, None),
    (100, "connected", "fast", 10, None),
    (100, "connected", "paper", 5, None),
    (200, "connected", "paper", 3, 5.0),
    (1000, "three_long", "fast", 5, None),
    (1000, "connected", "fast", 5, None),
    (10000, "three_long", "fast", 3, 0.1),
    (10000, "connected", "fast", 3, 1.0),
    (100000, "three_long", "fast", 3, 1.0),
    (100000, "connected", "fast", 1, 10.0),
]
#: CI's reduced table: fewer repetitions, and one 10,000-link plan of each class.
QUICK = [(n, c, s, max(2, r // 5), t) for n, c, s, r, t in CASES if n <= 1000] + [
    (n, c, s, 1, t) for n, c, s, _, t in CASES if n == 10000]
#: time/floor is a target from this many links on (below, fixed costs dominate the floor).
RATIO_FROM = 10000
RATIO_TARGET = 3.0


def run(cases) -> list[dict]:
    rows = []
    for n, cls, strategy, reps, target in cases:
        rng = np.random.default_rng(n)
        times, samples, fewest, segments, floors, references = [], [], [], [], [], []
        for _ in range(reps):
            p = random_problem(n, cls, rng)
            while cls == "three_long" and planner.component(p.lengths, p.start) != planner.component(p.lengths, p.goal):
                p = random_problem(n, cls, rng)  # time a problem that has a path
            began = time.perf_counter()
            res = planner.plan(p.lengths, p.start, p.goal, strategy=strategy)
            times.append(time.perf_counter() - began)
            if core.kernels() is not None:
                with core.reference():
                    began = time.perf_counter()
                    planner.plan(p.lengths, p.start, p.goal, strategy=strategy)
                    references.append(time.perf_counter() - began)
            samples.append(res.path.shape[0])
            fewest.append(res.path.shape[0] / res.stats["samples_min"])
            segments.append(len(res.moves))
            floors.append(trig_floor(res.path.shape))
        t = statistics.median(times)
        ratio = t / statistics.median(floors)
        verdicts = [] if target is None else [f"<= {target:g} s: {'met' if t <= target else 'MISSED'}"]
        if n >= RATIO_FROM:
            verdicts.append(f"floor x {RATIO_TARGET:g}: {'met' if ratio <= RATIO_TARGET else 'MISSED'}")
        rows.append({
            "n": n, "class": cls, "strategy": "torus" if res.moves[0].kind == planner.MoveKind.TORUS else res.strategy,
            "ms": 1e3 * t, "reference_ms": 1e3 * statistics.median(references) if references else float("nan"),
            "samples": int(statistics.median(samples)), "fewest": statistics.median(fewest),
            "segments": max(segments), "ratio": ratio, "target": "; ".join(verdicts),
        })
    return rows


def table(rows: list[dict]) -> str:
    lines = [header("n", "class", "strategy", f"median ms ({core.CORE} core)", "numpy reference ms", "reference / core",
                    "samples", "samples / fewest", "segments", "time/floor", "target")]
    for r in rows:
        lines.append(row(r["n"], r["class"], r["strategy"], f"{r['ms']:.3f}", f"{r['reference_ms']:.3f}",
                         f"{r['reference_ms'] / r['ms']:.2f}", r["samples"], f"{r['fewest']:.2f}", r["segments"],
                         f"{r['ratio']:.1f}", r["target"]))
    return "\n".join(lines)


def main() -> None:
    run_bench(__doc__, run, table, CASES, QUICK, "reduced table (n <= 1000, fewer repetitions)")


if __name__ == "__main__":
    main()
