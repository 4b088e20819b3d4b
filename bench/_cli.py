"""The shared command line of the benchmarks: `--quick` picks the reduced table CI runs."""

from __future__ import annotations

import argparse
from collections.abc import Callable


def run_bench(doc: str, run: Callable, table: Callable, cases: object, quick: object, quick_help: str) -> None:
    parser = argparse.ArgumentParser(description=doc)
    parser.add_argument("--quick", action="store_true", help=quick_help)
    args = parser.parse_args()
    print(table(run(quick if args.quick else cases)))
