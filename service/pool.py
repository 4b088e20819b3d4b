"""A bounded pool of worker processes for CPU-bound work (pebble's ProcessPool), so the event loop
never blocks and a worker that dies or hangs costs one request, not the service.

At most `workers` jobs run and `queue` more wait; a request beyond that is refused at once
(`Overloaded`, answered 503 with Retry-After). A job past the request's time limit, counted from
when a worker starts it (pebble's task timeout: a replacement worker's start-up or the queue does
not count), is cancelled for real: pebble kills the worker running it and starts a new one, so
the slot frees at once (`TimedOut`, 504). A worker that dies under a job (killed, out of memory, a crash) fails only
that job (`WorkerDied`, 503 with Retry-After) and is replaced within pebble's poll interval; a
worker killed while it held the pool's channel breaks pebble's pool as a whole, and then the pool
itself is replaced (its jobs fail as `WorkerDied`).
`begin_shutdown(grace_s)` (on SIGTERM) refuses new jobs (`ShuttingDown`, 503) and gives running
ones `grace_s` to finish, after which they too are answered `ShuttingDown` and their workers
stopped; `shutdown` stops every worker.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import math
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures.process import BrokenProcessPool
from typing import Any

import pebble

from service.endpoints import answers
from service.settings import Settings

#: Seconds a worker may take to start (spawn and imports) in the bound on a job's whole wait.
WORKER_START_S = 30.0


class Overloaded(Exception):
    """Every worker is busy and the queue is full."""


class TimedOut(Exception):
    """A job took longer than the request's time limit (its worker was killed and replaced)."""


class WorkerDied(Exception):
    """The worker process running a job ended without an answer (exit code in `args[0]`)."""


class ShuttingDown(Exception):
    """The pool is closing: no new jobs."""


class WorkerPool:
    """`run(timeout_s, fn, *args)` in a worker process; counts in `stats` for the metrics."""

    def __init__(self, workers: int, queue: int, refine_cache_size: int = 8, refine_cache_bytes: int = 256 << 20,
                 refine_step_bytes: int = 512 << 20) -> None:
        self.workers = workers
        self.capacity = workers + queue
        self.in_flight = 0
        self.ready = False
        self.closing = False
        self.drained: asyncio.Event | None = None  # set when the grace period after SIGTERM ends
        self.loop: asyncio.AbstractEventLoop | None = None
        self.worker_settings = (refine_cache_size, refine_cache_bytes, refine_step_bytes)
        self.stats = {"timeouts": 0, "worker_deaths": 0, "overloaded": 0, "pool_restarts": 0}
        self.pool = self._new_pool()

    @classmethod
    def of(cls, settings: Settings) -> WorkerPool:
        """The pool the settings describe."""
        return cls(settings.workers, settings.queue, *answers.worker_args(settings))

    def _new_pool(self) -> pebble.ProcessPool:
        return pebble.ProcessPool(max_workers=self.workers, initializer=answers.configure_worker,
                                  initargs=self.worker_settings, context=multiprocessing.get_context("spawn"))

    def _revive(self) -> None:
        """Replace pebble's pool when it broke (its status ERROR); the old one is stopped aside."""
        if self.closing or self.pool.active:
            return
        old, self.pool = self.pool, self._new_pool()
        self.stats["pool_restarts"] += 1
        threading.Thread(target=_dispose, args=(old,), daemon=True).start()

    def alive_workers(self) -> int:
        """Worker processes alive now (pebble replaces a dead one within about 0.1 s). pebble has
        no public accessor for its workers, so this reads its pool manager's table."""
        manager = getattr(self.pool, "_pool_manager", None)
        workers = getattr(getattr(manager, "worker_manager", None), "workers", {})
        return sum(1 for w in list(workers.values()) if w.is_alive())

    def serving(self) -> bool:
        """Ready for work: warmed up, not closing, the pool running with all its workers."""
        self._revive()
        return self.ready and not self.closing and self.pool.active and self.alive_workers() == self.workers

    async def warm_up(self, timeout_s: float = 120.0) -> None:
        """Start every worker and import the packages in it (each ping holds a worker briefly)."""
        self.loop = asyncio.get_running_loop()
        self.drained = asyncio.Event()
        await asyncio.wait_for(asyncio.gather(*(asyncio.wrap_future(self.pool.schedule(answers.ping, args=(0.2,)))
                                                for _ in range(self.workers))), timeout_s)
        self.ready = True

    def begin_shutdown(self, grace_s: float) -> None:
        """Refuse new jobs now and end running ones after `grace_s` (safe from a signal handler)."""
        self.closing = True
        if self.loop is not None and self.drained is not None:
            drained = self.drained
            self.loop.call_soon_threadsafe(lambda: self.loop.call_later(grace_s, drained.set))  # type: ignore[union-attr]

    def longest_wait(self, timeout_s: float) -> float:
        """The most a job may wait in all: behind a full queue (each job ahead running up to
        `timeout_s` after its worker started, `WORKER_START_S`) and then its own run."""
        return (timeout_s + WORKER_START_S) * math.ceil(self.capacity / self.workers)

    async def run(self, timeout_s: float, fn: Callable[..., Any], *args: Any) -> Any:
        """`fn(*args)` in a worker, stopped (`TimedOut`, its worker replaced) `timeout_s` after the
        worker started it: time in the queue, or a replacement worker's start, does not count."""
        if self.closing:
            raise ShuttingDown()
        if self.in_flight >= self.capacity:
            self.stats["overloaded"] += 1
            raise Overloaded()
        self.in_flight += 1
        future: concurrent.futures.Future | None = None
        try:
            self._revive()
            try:
                future = self.pool.schedule(fn, args=args, timeout=timeout_s)
            except RuntimeError:  # broke since the check: replace it once
                self._revive()
                future = self.pool.schedule(fn, args=args, timeout=timeout_s)
            answer = asyncio.wrap_future(future)
            if self.drained is None:
                return await asyncio.wait_for(answer, self.longest_wait(timeout_s))
            drain = asyncio.ensure_future(self.drained.wait())
            try:
                done, _ = await asyncio.wait({answer, drain}, timeout=self.longest_wait(timeout_s),
                                             return_when=asyncio.FIRST_COMPLETED)
            finally:
                drain.cancel()
            if answer in done:
                return answer.result()
            answer.cancel()
            if drain in done:
                raise ShuttingDown()
            raise TimeoutError()
        except TimeoutError:
            self.stats["timeouts"] += 1
            raise TimedOut() from None
        except pebble.ProcessExpired as exc:
            self.stats["worker_deaths"] += 1
            raise WorkerDied(exc.exitcode) from None
        except BrokenProcessPool:
            self.stats["worker_deaths"] += 1
            raise WorkerDied(None) from None
        finally:
            self.in_flight -= 1
            if future is not None and not future.done():
                future.cancel()  # a timed-out or abandoned job: pebble kills its worker

    def shutdown(self, grace_s: float = 10.0) -> None:
        """Refuse new jobs, let running ones finish for up to `grace_s`, then stop every worker."""
        self.closing = True
        self.pool.close()
        deadline = time.monotonic() + grace_s
        while self.in_flight and time.monotonic() < deadline:
            time.sleep(0.05)
        self.pool.stop()
        self.pool.join(timeout=10)


def _dispose(pool: pebble.ProcessPool) -> None:
    """Stop a broken pebble pool and its workers (in a thread: joining may take a moment)."""
    try:
        pool.stop()
        pool.join(timeout=10)
    except Exception:  # noqa: BLE001 - a broken pool may fail to stop cleanly; its processes are killed
        for pid in list(getattr(getattr(getattr(pool, "_pool_manager", None), "worker_manager", None), "workers", {})):
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
