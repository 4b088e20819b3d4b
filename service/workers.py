"""A bounded pool of worker processes for CPU-bound work, so the event loop never blocks.

At most `workers` jobs run and `queue` more wait; a request beyond that is refused at once
(`Overloaded`, answered 503 with Retry-After). A job that outlives the request's time limit is
answered 504; its slot frees when the worker finishes it.
"""

from __future__ import annotations

import asyncio
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

from . import jobs


class Overloaded(Exception):
    """Every worker is busy and the queue is full."""


class TimedOut(Exception):
    """A job took longer than the request's time limit."""


class WorkerPool:
    def __init__(self, workers: int, queue: int, refine_cache_size: int = 8) -> None:
        self.capacity = workers + queue
        self.in_flight = 0
        self.executor = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                            initializer=jobs.configure_worker, initargs=(refine_cache_size,))
        self.ready = False

    async def warm_up(self) -> None:
        loop = asyncio.get_running_loop()
        await asyncio.gather(*(loop.run_in_executor(self.executor, jobs.ping) for _ in range(self.executor._max_workers)))
        self.ready = True

    async def run(self, timeout_s: float, fn, *args):
        if self.in_flight >= self.capacity:
            raise Overloaded()
        self.in_flight += 1
        loop = asyncio.get_running_loop()
        future = loop.run_in_executor(self.executor, fn, *args)

        def release(_f) -> None:
            self.in_flight -= 1

        future.add_done_callback(release)
        try:
            return await asyncio.wait_for(asyncio.shield(future), timeout_s)
        except TimeoutError:
            raise TimedOut() from None

    def shutdown(self) -> None:
        self.executor.shutdown(wait=False, cancel_futures=True)
