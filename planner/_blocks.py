"""Row blocks: a large `(K, n)` array is processed a block of rows at a time, so that the
temporaries of each step stay in the processor's cache instead of round-tripping through memory
(at 10,000 links and more this is most of the time of elementwise work), and large arrays'
blocks run on `THREADS` threads (NumPy releases the GIL inside its loops).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor

#: About this many array entries per block (tuned in bench/plan.py's 10,000-link rows: 2**14
#: to 2**17 were tried, 2**16 was fastest).
BLOCK = 1 << 16
#: Arrays of at least this many entries are done on several threads.
PARALLEL_FROM = 1 << 20
#: Threads for large arrays: `NBAR_PLANNER_THREADS`, else the processors this process may use.
THREADS = max(1, int(os.environ.get("NBAR_PLANNER_THREADS") or len(os.sched_getaffinity(0))))

_PREFIX = "nbar-blocks"
_pool: ThreadPoolExecutor | None = None
_lock = threading.Lock()


def row_blocks(rows: int, width: int) -> Iterator[tuple[int, int]]:
    """`(lo, hi)` row ranges covering `range(rows)`, each about `BLOCK` entries of `width` columns."""
    step = max(1, BLOCK // max(width, 1))
    for lo in range(0, rows, step):
        yield lo, min(rows, lo + step)


def for_blocks(rows: int, width: int, work: Callable[[int, int], None]) -> None:
    """Call `work(lo, hi)` for every block of `row_blocks(rows, width)`; the blocks must be
    independent (each writes only its own rows). Large arrays use `THREADS` threads; the first
    exception is raised here."""
    global _pool
    if rows * width <= BLOCK:  # one block (most calls on small linkages)
        if rows:
            work(0, rows)
        return
    nested = threading.current_thread().name.startswith(_PREFIX)  # a block's own blocks: no waiting on the pool
    if THREADS == 1 or rows * width < PARALLEL_FROM or nested:
        for lo, hi in row_blocks(rows, width):
            work(lo, hi)
        return
    with _lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(THREADS, thread_name_prefix=_PREFIX)
        pool = _pool
    for _ in pool.map(lambda block: work(*block), row_blocks(rows, width)):
        pass


def _forget_pool() -> None:
    """In a forked child the pool's threads do not exist: start a new pool when needed."""
    global _pool, _lock
    _pool, _lock = None, threading.Lock()


os.register_at_fork(after_in_child=_forget_pool)
