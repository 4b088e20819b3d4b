"""A bounded pool of worker processes for CPU-bound work (pebble's ProcessPool), so the event loop
never blocks and a worker that dies or hangs costs one request, not the service.

Admission (`service.admission`): a request is admitted while the work already admitted, at the
workers' measured cost per kind, would let it start within `NBAR_MAX_WAIT_S` and fewer than
`NBAR_QUEUE` requests wait; else it is refused (`Overloaded`, 503 with Retry-After). Admitted
requests wait here, first come first served, and at most `PREFETCH` per worker are handed to
pebble, each in a slot of a flag array the workers share: a request whose client has gone is
dropped from the queue before it runs, or, once handed over, its flag is raised, so a worker
that has not started it skips it and one that is running it stops at its next deadline check
(`planner.clock`). A job past the request's time limit, counted from when a worker starts it
(pebble's task timeout: a replacement worker's start-up or the queue does not count), is
cancelled for real: pebble kills the worker running it and starts a new one, so the slot frees
at once (`TimedOut`, 504). A worker that dies under a job (killed, out of memory, a crash) fails
only that job (`WorkerDied`, 503 with Retry-After) and is replaced within pebble's poll interval;
a worker killed while it held the pool's channel breaks pebble's pool as a whole, and then the
pool itself is replaced (its jobs fail as `WorkerDied`).
`begin_shutdown(grace_s)` (on SIGTERM) refuses new jobs (`ShuttingDown`, 503) and gives running
ones `grace_s` to finish, after which they too are answered `ShuttingDown` and their workers
stopped; `shutdown` stops every worker.
"""

from __future__ import annotations

import asyncio
import bisect
import collections
import concurrent.futures
import functools
import math
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Awaitable, Callable
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

import pebble

from planner import clock
from service.admission import Admission, Cost, CostModel, Refusal
from service.endpoints import answers
from service.settings import Settings

#: Seconds a worker may take to start (spawn and imports) in the bound on a job's whole wait.
WORKER_START_S = 30.0
#: Jobs handed to pebble per worker: enough that a worker finds its next job waiting when it ends
#: one, while the event loop is busy (a job handed over and then dropped is skipped in microseconds).
PREFETCH = 8
#: Upper bounds (seconds) of the queue-wait histogram's buckets.
WAIT_BUCKETS = (0.001, 0.005, 0.01, 0.05, 0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 30.0, math.inf)


class Overloaded(Exception):
    """Not admitted: `refusal` says why and when to retry."""

    def __init__(self, refusal: Refusal) -> None:
        super().__init__(refusal.detail)
        self.refusal = refusal


class TimedOut(Exception):
    """A job took longer than the request's time limit (its worker was killed and replaced)."""


class WorkerDied(Exception):
    """The worker process running a job ended without an answer (exit code in `args[0]`)."""


class ShuttingDown(Exception):
    """The pool is closing: no new jobs."""


class ClientGone(Exception):
    """The client of a request left before its answer: the work was dropped or called off."""


@dataclass
class _Ticket:
    """An admitted job: what it runs, its cost and estimate, and where it is."""

    fn: Callable[..., Any]
    args: tuple
    timeout_s: float
    cost: Cost
    estimate: float
    admitted: float = field(default_factory=time.monotonic)
    handed: asyncio.Future = field(default_factory=lambda: asyncio.get_running_loop().create_future())
    answer: asyncio.Future | None = None  # the job's (value, (began, seconds)), once handed to pebble
    future: concurrent.futures.Future | None = None
    slot: int = -1
    finished: bool = False


@dataclass
class WaitHistogram:
    """Queue waits (seconds from admission to a worker starting the job), in `WAIT_BUCKETS`."""

    counts: list[int] = field(default_factory=lambda: [0] * len(WAIT_BUCKETS))
    total: float = 0.0

    def observe(self, seconds: float) -> None:
        self.counts[bisect.bisect_left(WAIT_BUCKETS, seconds)] += 1
        self.total += seconds


class WorkerPool:
    """`run(timeout_s, fn, *args, cost=...)` in a worker process; counts in `stats`, `admitted`
    and `waits` for the metrics."""

    def __init__(self, workers: int, queue: int, max_wait_s: float, refine_cache_size: int = 8,
                 refine_cache_bytes: int = 256 << 20, refine_step_bytes: int = 512 << 20) -> None:
        self.workers = workers
        self.capacity = workers + queue
        self.admission = Admission(workers, queue, max_wait_s)
        self.costs = CostModel()
        self.waiting: collections.deque[_Ticket] = collections.deque()
        self.handed = 0  # jobs given to pebble and not finished
        self.ahead_s = 0.0  # the estimates of every admitted job not finished
        self.ready = False
        self.closing = False
        self.drained: asyncio.Future | None = None  # done when the grace period after SIGTERM ends
        self.loop: asyncio.AbstractEventLoop | None = None
        context = multiprocessing.get_context("spawn")
        self.flags = context.RawArray("b", PREFETCH * workers)  # a slot's flag: its job is called off
        self.free_slots = list(range(PREFETCH * workers))
        self.worker_settings = (refine_cache_size, refine_cache_bytes, refine_step_bytes)
        self.stats = {"timeouts": 0, "worker_deaths": 0, "pool_restarts": 0, "dropped_queued": 0, "dropped_running": 0}
        self.admitted: collections.Counter[str] = collections.Counter()
        self.waits = WaitHistogram()
        self.pool = self._new_pool()

    @classmethod
    def of(cls, settings: Settings) -> WorkerPool:
        """The pool the settings describe."""
        return cls(settings.workers, settings.queue, settings.max_wait_s, *answers.worker_args(settings))

    @property
    def in_flight(self) -> int:
        """Jobs admitted and not finished (waiting here or handed to pebble)."""
        return len(self.waiting) + self.handed

    def _new_pool(self) -> pebble.ProcessPool:
        return pebble.ProcessPool(max_workers=self.workers, initializer=_configure,
                                  initargs=(self.flags, *self.worker_settings), context=multiprocessing.get_context("spawn"))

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
        self.drained = self.loop.create_future()
        await asyncio.wait_for(asyncio.gather(*(asyncio.wrap_future(self.pool.schedule(answers.ping, args=(0.2,)))
                                                for _ in range(self.workers))), timeout_s)
        self.ready = True

    def begin_shutdown(self, grace_s: float) -> None:
        """Refuse new jobs now and end running ones after `grace_s` (safe from a signal handler)."""
        self.closing = True
        if self.loop is not None and self.drained is not None:
            drained = self.drained

            def end() -> None:
                if not drained.done():
                    drained.set_result(None)

            self.loop.call_soon_threadsafe(lambda: self.loop.call_later(grace_s, end))  # type: ignore[union-attr]

    def expected_wait(self) -> float:
        """Seconds a job admitted now is expected to wait for a worker."""
        return self.admission.expected_wait(self.ahead_s)

    def refusal(self, timeout_s: float) -> Refusal | None:
        """Why a job with the time limit `timeout_s` would not be admitted now, or None (the rule
        of `Admission.refusal`; `ShuttingDown` is raised while closing)."""
        if self.closing:
            raise ShuttingDown()
        return self.admission.refusal(self.ahead_s, max(0, self.in_flight - self.workers), timeout_s)

    def longest_wait(self, timeout_s: float) -> float:
        """The most a job may wait in all: behind a full queue (each job ahead running up to
        `timeout_s` after its worker started, `WORKER_START_S`) and then its own run."""
        return (timeout_s + WORKER_START_S) * math.ceil(self.capacity / self.workers)

    async def run(self, timeout_s: float, fn: Callable[..., Any], *args: Any, cost: Cost | None = None,
                  gone: Awaitable[Any] | None = None, admit: bool = True) -> Any:
        """`fn(*args)` in a worker, stopped (`TimedOut`, its worker replaced) `timeout_s` after the
        worker started it: time in the queue, or a replacement worker's start, does not count.
        `cost` is what the job is expected to take (default one unit of kind "job"); when `gone`
        completes first (the client left), the job is dropped or called off (`ClientGone`).
        `admit=False` (a job's chunk, which is there to wait) skips the admission rule: the job
        still counts as work ahead of the others."""
        refused = self.refusal(timeout_s)
        if refused is not None and admit:
            raise Overloaded(refused)
        cost = cost or Cost("job")
        ticket = _Ticket(fn, args, timeout_s, cost, self.costs.estimate(cost))
        self.ahead_s += ticket.estimate
        self.admitted[cost.kind] += 1
        self.waiting.append(ticket)
        self._hand_over()
        try:
            return await self._outcome(ticket, gone)
        finally:
            if not ticket.handed.done():  # still queued: it never runs
                self.waiting.remove(ticket)
                self._finish(ticket)

    async def _outcome(self, ticket: _Ticket, gone: Awaitable[Any] | None) -> Any:
        """The job's value, once it ran; the pool's failures as exceptions."""
        left = None if gone is None else asyncio.ensure_future(gone)
        watched: set[asyncio.Future] = {f for f in (ticket.handed, left, self.drained) if f is not None}
        try:
            deadline = time.monotonic() + self.longest_wait(ticket.timeout_s)
            waiting_for: asyncio.Future[Any] = ticket.handed
            while True:
                done, _ = await asyncio.wait(watched, timeout=max(0.0, deadline - time.monotonic()),
                                             return_when=asyncio.FIRST_COMPLETED)
                if not done:
                    self._abandon(ticket)
                    self.stats["timeouts"] += 1
                    raise TimedOut()
                if waiting_for in done:
                    if waiting_for is ticket.handed:  # now wait for its answer
                        watched.discard(ticket.handed)
                        assert ticket.answer is not None  # set when handed over
                        waiting_for = ticket.answer
                        watched.add(waiting_for)
                        continue
                    value, _ = waiting_for.result()
                    return value
                if self.drained is not None and self.drained.done():
                    self._abandon(ticket)
                    raise ShuttingDown()
                self._drop(ticket)  # the client left
                raise ClientGone()
        except asyncio.CancelledError:
            self._abandon(ticket)
            raise
        except pebble.ProcessExpired as exc:
            self.stats["worker_deaths"] += 1
            raise WorkerDied(exc.exitcode) from None
        except BrokenProcessPool:
            self.stats["worker_deaths"] += 1
            raise WorkerDied(None) from None
        except concurrent.futures.TimeoutError:
            self.stats["timeouts"] += 1
            raise TimedOut() from None
        finally:
            if left is not None:
                left.cancel()

    def _hand_over(self) -> None:
        """Give pebble the first waiting jobs while a slot is free."""
        while self.waiting and self.free_slots:
            ticket = self.waiting.popleft()
            slot = self.free_slots.pop()
            self.flags[slot] = 0
            ticket.slot = slot
            self.handed += 1
            ticket.future = future = self._schedule(slot, ticket)
            ticket.answer = asyncio.wrap_future(future)
            ticket.answer.add_done_callback(functools.partial(self._ran, ticket))
            ticket.handed.set_result(None)

    def _schedule(self, slot: int, ticket: _Ticket) -> concurrent.futures.Future:
        """Hand `ticket` to pebble in `slot` (a broken pool is replaced once); a pool that cannot
        take it gives a future failed as a broken pool (the job answers `WorkerDied`)."""
        for _ in range(2):
            self._revive()
            try:
                return self.pool.schedule(_in_slot, args=(slot, ticket.fn, ticket.args), timeout=ticket.timeout_s)
            except RuntimeError:  # broke since the check, or closed
                continue
        failed: concurrent.futures.Future = concurrent.futures.Future()
        failed.set_exception(BrokenProcessPool("the worker pool cannot take jobs"))
        return failed

    def _ran(self, ticket: _Ticket, answer: asyncio.Future) -> None:
        """A handed job ended (on the event loop): learn its cost, free its slot, hand over more."""
        if not answer.cancelled() and answer.exception() is None:
            _, (began, seconds) = answer.result()
            if seconds >= 0:
                self.costs.observe(ticket.cost, seconds)
                self.waits.observe(max(0.0, began - ticket.admitted))
        self.handed -= 1
        self.free_slots.append(ticket.slot)
        self._finish(ticket)
        self._hand_over()

    def _finish(self, ticket: _Ticket) -> None:
        if not ticket.finished:
            ticket.finished = True
            self.ahead_s = max(0.0, self.ahead_s - ticket.estimate) if self.in_flight else 0.0

    def _drop(self, ticket: _Ticket) -> None:
        """The client left: a queued job never runs; a handed one is called off (its worker skips
        it or stops at its next deadline check) and no longer counts as work ahead."""
        if ticket.handed.done():
            self.flags[ticket.slot] = 1
            self.stats["dropped_running"] += 1
            self._finish(ticket)  # what is left of it is short: no longer work ahead
        else:
            self.stats["dropped_queued"] += 1

    def _abandon(self, ticket: _Ticket) -> None:
        """Stop a handed job for real (a time-out, the end of the grace period, a cancelled
        request): pebble kills its worker."""
        if ticket.future is not None and not ticket.future.done():
            ticket.future.cancel()

    def shutdown(self, grace_s: float = 10.0) -> None:
        """Refuse new jobs, let running ones finish for up to `grace_s`, then stop every worker."""
        self.closing = True
        self.pool.close()
        deadline = time.monotonic() + grace_s
        while self.in_flight and time.monotonic() < deadline:
            time.sleep(0.05)
        self.pool.stop()
        self.pool.join(timeout=10)


#: In a worker process: the flags of the pool's slots.
_flags: Any = None


def _configure(flags: Any, *settings: Any) -> None:
    """A worker process's initializer: the slots' flags, and the settings that live in the worker."""
    global _flags
    _flags = flags
    answers.configure_worker(*settings)


def _in_slot(slot: int, fn: Callable[..., Any], args: tuple) -> tuple[Any, tuple[float, float]]:
    """In a worker: `fn(*args)` unless its slot's flag is up, called off when the flag goes up;
    the value with when it began (`time.monotonic()`, one clock for every process) and the
    seconds it took (-1 when skipped)."""
    flags = _flags
    began = time.monotonic()
    if flags[slot]:
        return None, (began, -1.0)
    with clock.call_off_when(lambda: flags[slot] != 0):
        value = fn(*args)
    return value, (began, time.monotonic() - began)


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
