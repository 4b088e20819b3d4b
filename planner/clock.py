"""The clock that long searches and solves read at their deadline checks: `time.perf_counter()`,
or infinitely late once the work has been called off. A service worker whose client has gone
installs a check with `call_off_when`; the obstacle search's time checks, the refiners' solve
loops and Ipopt's iteration callback then stop at their next check, the way they stop at their
own deadline (the answer is discarded)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

__all__ = ["call_off_when", "called_off", "now"]

_check: Callable[[], bool] | None = None


def called_off() -> bool:
    """Whether the work running now has been called off."""
    return _check is not None and _check()


def now() -> float:
    """`time.perf_counter()`, or `inf` once the work has been called off: every deadline has
    passed then."""
    return math.inf if called_off() else time.perf_counter()


@contextmanager
def call_off_when(check: Callable[[], bool] | None) -> Iterator[None]:
    """Within the block, the work is called off once `check()` is true (None: never)."""
    global _check
    previous, _check = _check, check
    try:
        yield
    finally:
        _check = previous
