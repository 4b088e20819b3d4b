"""The planners a user would pick instead, on the same seeded problems, in one run: OMPL's
constrained planning (RRTConnect in the projected and the atlas state spaces, see
`bench/_ompl.py` for the encoding) and the paper's local method, beside the complete planner.

Problems for each n: the first `--with-path` problems of the paper table's distribution
(`bench.paper_table.problems`, lengths U(0.1, 1)) that have a path, and `--no-path` problems
of the "three_long" family whose start and goal lie in different components (the topology's
decision, `bench.paper_table.has_path`). OMPL gets `--limit` seconds per problem; its time counts `solve` only.
"time / ours" is the median over the problems a peer solved of its time divided by the
complete planner's time on the same problem. OMPL checks its time limit between tree
extensions, so one long extension can overrun it; such paths count as solved and the table says
how many came back past the limit.

Run: `python -m bench.peers` (needs the `bench` extra: `pip install -e '.[bench]'`);
`--quick` runs n in {4, 6, 10} with 3 + 1 problems and a 0.5 s limit, as CI does.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

import planner
from bench._ompl import SPACES, ompl_plan
from bench._table import header, row
from bench.paper_table import has_path, problems
from planner.loop.local import local_plan
from planner.random import random_problem

SIZES = (4, 6, 10, 16, 40, 100)
QUICK_SIZES = (4, 6, 10)


@dataclass(frozen=True)
class Attempt:
    """One planner on one problem: whether it returned a path, seconds, and the path's
    largest relative closure residual (NaN without a path)."""

    solved: bool
    seconds: float
    closure_max: float


def with_path(n: int, count: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The first `count` paper-table problems of size `n` that have a path."""
    found = [p for p in problems(n, 10 * count, "uniform", seed=4000 + n) if has_path(*p)]
    return found[:count]


def no_path(n: int, count: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """`count` three-long-link problems of size `n` with start and goal in different components."""
    rng = np.random.default_rng(5000 + n)
    out = []
    while len(out) < count:
        p = random_problem(n, "three_long", rng)
        if not has_path(p.lengths, p.start, p.goal):
            out.append((p.lengths, p.start, p.goal))
    return out


def ours(lengths, start, goal, _limit: float) -> Attempt:
    t0 = time.perf_counter()
    res = planner.plan(lengths, start, goal)
    seconds = time.perf_counter() - t0
    if not res.exists:
        return Attempt(False, seconds, float("nan"))
    planner.check_path(lengths, res.path, start=start, goal=goal)
    return Attempt(True, seconds, float(planner.closure_residual(lengths, res.path).max()))


def local(lengths, start, goal, _limit: float) -> Attempt:
    t0 = time.perf_counter()
    res = local_plan(lengths, start, goal)
    return Attempt(res.success, time.perf_counter() - t0, res.closure_max if res.success else float("nan"))


def ompl(space: str) -> Callable[..., Attempt]:
    def run(lengths, start, goal, limit: float) -> Attempt:
        res = ompl_plan(lengths, start, goal, space, limit)
        return Attempt(res.solved, res.seconds, res.closure_max)

    return run


PLANNERS: dict[str, Callable[..., Attempt]] = {
    "complete (ours)": ours,
    **{f"OMPL RRTConnect, {space}": ompl(space) for space in SPACES},
    "local method (paper)": local,
}


def rows(n: int, count: int, nopath: int, limit: float) -> Iterator[str]:
    solvable, unsolvable = with_path(n, count), no_path(n, nopath)
    results = {name: ([run(*p, limit) for p in solvable], [run(*p, limit) for p in unsolvable]) for name, run in PLANNERS.items()}
    base = [a.seconds for a in results["complete (ours)"][0]]
    for name, (good, bad) in results.items():
        solved = [k for k, a in enumerate(good) if a.solved]
        med = f"{1e3 * np.median([good[k].seconds for k in solved]):.3g}" if solved else "-"
        over = sum(good[k].seconds > limit for k in solved) if name.startswith("OMPL") else 0
        if over:
            med += f" ({over} past the limit)"
        closure = f"{max(good[k].closure_max for k in solved):.1e}" if solved else "-"
        false_paths = sum(a.solved for a in bad)
        spent = np.median([a.seconds for a in bad]) if bad else float("nan")
        if name == "complete (ours)":
            verdict = f"proves no path ({len(bad) - false_paths}/{len(bad)}), {1e3 * spent:.2g} ms"
        elif name.startswith("OMPL"):
            verdict = f"no answer after {spent:.2g} s (limit {limit:g} s)"
        else:
            verdict = f"stops after {1e3 * spent:.2g} ms, cannot tell"
        if false_paths and name != "complete (ours)":
            verdict += f"; {false_paths} path(s) that cannot exist"
        ratio = f"{np.median([good[k].seconds / base[k] for k in solved]):.3g}" if solved else "-"
        yield row(n, name, f"{len(solved)}/{len(good)}", med, closure, verdict, ratio)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="n in {4, 6, 10}, 3 + 1 problems, 0.5 s limit (CI)")
    parser.add_argument("--with-path", type=int, default=10, help="problems with a path per n (default 10)")
    parser.add_argument("--no-path", type=int, default=3, help="problems without a path per n (default 3)")
    parser.add_argument("--limit", type=float, default=5.0, help="OMPL's time limit per problem, s (default 5)")
    args = parser.parse_args()
    sizes, count, nopath, limit = (QUICK_SIZES, 3, 1, 0.5) if args.quick else (SIZES, args.with_path, args.no_path, args.limit)
    for name, value in (("--with-path", count), ("--no-path", nopath)):
        if value < 1:
            parser.error(f"{name} must be at least 1, got {value}")
    if not limit > 0:
        parser.error(f"--limit must be positive, got {limit}")
    warm = with_path(5, 1)[0]
    for run in PLANNERS.values():  # first calls pay for imports and caches: not measured
        run(*warm, limit)
    print(f"{count} problems with a path and {nopath} without per n; OMPL time limit {limit:g} s\n")
    print(header("links", "planner", "solved / with a path", "median ms to a path", "closure max",
                 "on problems without a path", "time / ours"))
    for n in sizes:
        print(f"peers: n = {n} ...", file=sys.stderr, flush=True)
        for line in rows(n, count, nopath, limit):
            print(line, flush=True)


if __name__ == "__main__":
    main()
