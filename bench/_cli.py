"""The shared command line of the benchmarks: `--quick` picks the reduced table CI runs; and
`exit_on_sigterm`, so that a benchmark stopped by SIGTERM stops the servers it started."""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Callable


def exit_on_sigterm() -> None:
    """Make SIGTERM raise `SystemExit`, so the `finally` blocks that stop a benchmark's servers,
    workers and Redis run (by default SIGTERM ends Python at once and leaves them running)."""
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))


def run_bench(doc: str, run: Callable, table: Callable, cases: object, quick: object, quick_help: str) -> None:
    parser = argparse.ArgumentParser(description=doc)
    parser.add_argument("--quick", action="store_true", help=quick_help)
    args = parser.parse_args()
    print(table(run(quick if args.quick else cases)))
