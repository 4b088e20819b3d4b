"""The `nbar` command line. `nbar demo` plans the paper's Fig. 1 six-bars and prints the
answers and the moves."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import numpy as np

import planner
from planner.examples import fig1_six_bars


def _demo(args: argparse.Namespace) -> int:
    out = sys.stdout
    out.write("nbar demo: the two six-bars of the paper's Fig. 1 (same base, slightly different lengths)\n")
    out.write("goal = start mirrored across the base line\n\n")
    for name, problem in fig1_six_bars().items():
        topo = planner.topology(problem.lengths)
        out.write(f"== six-bar '{name}'\n")
        out.write(f"   lengths   {np.array2string(problem.lengths, precision=3)}\n")
        out.write(f"   topology  {topo.kind}, long links {list(topo.long_links)}, "
                  f"{topo.components} component(s), dimension {topo.dimension}\n")
        out.write(f"   start     {np.array2string(problem.start, precision=3)}\n")
        out.write(f"   goal      {np.array2string(problem.goal, precision=3)}\n")
        for strategy in ("fast", "paper"):
            res = planner.plan(problem.lengths, problem.start, problem.goal,
                               max_step=args.max_step, strategy=strategy)
            seconds = res.stats["seconds"]
            if not res.exists:
                out.write(f"   [{strategy}] NO PATH ({seconds * 1e3:.2f} ms): {res.reason}\n")
                break
            out.write(f"   [{strategy}] path found: {res.path.shape[0]} samples, "
                      f"{len(res.moves)} move(s), {seconds * 1e3:.2f} ms\n")
            for move in res.moves:
                out.write(f"      {move.kind:<18} samples {move.start:>4}..{move.end:<4} links {list(move.links)}\n")
        out.write("\n")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="nbar", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="plan the paper's Fig. 1 six-bars and print the moves")
    demo.add_argument("--max-step", type=float, default=0.05, help="radians between samples (default 0.05)")
    demo.set_defaults(run=_demo)
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except planner.PlannerError as exc:
        print(f"nbar: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
