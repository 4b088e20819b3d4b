"""The paper's table (section 4): for each n, how many of 200 random problems have a path
(the Kapovich-Millson decision: connected C-space, or start and goal in one component; the
test suite checks the planner against an independent implementation of it in tests/truth.py),
how many the complete planner solves (every path checked by `planner.check_path`), and
how many the local method solves, beside the paper's own columns.

The paper does not state its distribution. Ours: link lengths i.i.d. from a distribution below
(redrawn when the longest exceeds half the total), start and goal from the O(n) sampler of
`planner.random` (diagonals uniform in their feasible intervals, triangle signs uniform), with
a common random base angle. The existence column depends on the length distribution, so three
are shown: "uniform" U(0.1, 1), "wide" U(0.01, 1) and "log" 10^U(-2, 0).
Run: `python -m bench.paper_table` (`--quick` for 20 problems per n).
"""

from __future__ import annotations

import argparse

import numpy as np

import planner
from bench._table import header
from bench._table import row as table_row
from planner.loop.local import local_plan
from planner.random import random_configuration

PAPER = {4: (102, 59), 5: (160, 67), 6: (192, 87), 8: (199, 107), 10: (200, 157), 12: (200, 171), 16: (200, 191)}
DISTRIBUTIONS = {
    "uniform": lambda rng, n: rng.uniform(0.1, 1.0, n),
    "wide": lambda rng, n: rng.uniform(0.01, 1.0, n),
    "log": lambda rng, n: 10.0 ** rng.uniform(-2.0, 0.0, n),
}


def has_path(lengths, start, goal) -> bool:
    """Whether a path exists: the C-space is connected, or start and goal share the component."""
    linkage = planner.Linkage(lengths)
    return bool(linkage.components(start) == linkage.components(goal))


def problems(n: int, count: int, distribution: str, seed: int):
    rng = np.random.default_rng(seed)
    draw = DISTRIBUTIONS[distribution]
    out = []
    while len(out) < count:
        lengths = draw(rng, n)
        if lengths.max() >= 0.5 * lengths.sum():
            continue
        base = float(rng.uniform(-np.pi, np.pi))
        out.append((lengths, random_configuration(lengths, rng, base), random_configuration(lengths, rng, base)))
    return out


def row(n: int, count: int, distribution: str, with_local: bool) -> dict:
    exist = complete = local = 0
    for lengths, start, goal in problems(n, count, distribution, seed=1000 * n + len(distribution)):
        truth = has_path(lengths, start, goal)
        exist += truth
        res = planner.plan(lengths, start, goal)
        if res.exists:
            planner.check_path(lengths, res.path, start=start, goal=goal)
        complete += res.exists and truth
        if with_local:
            local += local_plan(lengths, start, goal).success
    return {"exist": exist, "complete": complete, "local": local}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="20 problems per n")
    args = parser.parse_args()
    count = 20 if args.quick else 200
    print(f"{count} problems per n; local method: planner.loop.local.LocalOptions() defaults\n")
    print(header("links", "with a path (uniform)", "complete planner", "local method", "paper: with a path",
                 "paper: local", "with a path (wide)", "with a path (log)"))
    for n, (paper_exist, paper_local) in PAPER.items():
        main_row = row(n, count, "uniform", with_local=True)
        wide = row(n, count, "wide", with_local=False)
        log = row(n, count, "log", with_local=False)
        for r in (main_row, wide, log):
            if r["complete"] != r["exist"]:
                raise SystemExit(f"complete planner disagrees with the topology's decision at n = {n}")
        print(table_row(n, main_row["exist"], main_row["complete"], main_row["local"], paper_exist, paper_local,
                        wide["exist"], log["exist"]))


if __name__ == "__main__":
    main()
