"""`nbar worker`: takes chunk messages from Redis (Dramatiq) and runs each in a child process, so
that a cancel (the job's status in Redis, polled every `CANCEL_POLL_S`) stops the work at once by
killing that child, and a child that dies is replaced. The children die with the worker
(PR_SET_PDEATHSIG), so a killed worker leaves nothing computing; its unacknowledged messages
go back to the queue once its heartbeat (sent every quarter of NBAR_JOBS_HEARTBEAT_S, also
while every thread is busy) stops. SIGTERM stops taking messages and lets running chunks end.
"""

from __future__ import annotations

import concurrent.futures
import ctypes
import multiprocessing
import signal
import sys
import threading
from dataclasses import dataclass

import pebble

from .. import jobs
from ..caps import Caps
from ..settings import Settings
from . import work
from .distributed import QUEUE, WorkerStore
from .records import FINAL, JobStatus

#: Seconds between checks of a running chunk's job for a cancel.
CANCEL_POLL_S = 0.2
#: Runs of a chunk whose child process died before the job fails.
RETRIES = 3
PR_SET_PDEATHSIG = 1


@dataclass
class _State:
    store: WorkerStore
    pool: pebble.ProcessPool
    caps: Caps
    timeout_s: float


_STATE: _State | None = None


def _child_init(refine_cache_size: int) -> None:
    """A child's initializer: die with the worker (Linux), and the worker settings."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):  # not Linux: the child ends when its pipe breaks instead
        pass
    jobs.configure_worker(refine_cache_size)


def _run(state: _State, job: str, rec, payload: bytes, k: int) -> work.ChunkResult | None:
    """Chunk k's result, or None when the job was cancelled (its child killed) or failed."""
    for _ in range(RETRIES + 1):
        future = state.pool.schedule(work.run_chunk, args=(rec.item_operation, payload, k * rec.chunk_size, rec.batch,
                                                           state.caps), timeout=state.timeout_s)
        while not future.done():
            concurrent.futures.wait([future], timeout=CANCEL_POLL_S)
            if not future.done() and state.store.cancelled(job):
                future.cancel()  # pebble kills the child running it
                return None
        try:
            return future.result()
        except TimeoutError:
            state.store.fail(job, {"status": 504, "detail": f"a chunk ran longer than {state.timeout_s:g} s "
                                                            "(NBAR_JOB_TIMEOUT_S); its work was stopped"})
            return None
        except pebble.ProcessExpired:
            continue  # the child died (out of memory, killed): run the chunk again
    state.store.fail(job, {"status": 503, "detail": f"the processes running a chunk died {RETRIES + 1} times"})
    return None


def run_chunk_message(job: str, k: int) -> None:
    """The actor: run chunk `k` of `job` unless the job is gone, finished or cancelled."""
    state = _STATE
    if state is None:  # pragma: no cover - only `main` runs actors
        raise RuntimeError("chunk messages run in `nbar worker`")
    rec = state.store.record(job)
    if rec is None or rec.status in FINAL or state.store.start(rec) != JobStatus.RUNNING:
        return
    payload = state.store.chunk(job, k)
    if payload is None:
        return  # expired
    out = _run(state, job, rec, payload, k)
    if out is not None:
        state.store.finish(rec, k, out)


def main(threads: int | None = None) -> int:
    """Run until SIGTERM or SIGINT; `threads` chunks at a time (default NBAR_WORKERS)."""
    global _STATE
    settings = Settings()
    if not settings.jobs_url:
        print("nbar worker: set NBAR_JOBS_URL=redis://host:port/db (the API's too)", file=sys.stderr)
        return 2
    threads = threads or settings.workers
    import dramatiq  # its default prefetch (2 per thread) keeps the next chunk at hand while one runs

    from .broker import chunk_actor

    actor = chunk_actor(settings.jobs_url, settings.jobs_heartbeat_s)
    pool = pebble.ProcessPool(max_workers=threads, initializer=_child_init, initargs=(settings.refine_cache_size,),
                              context=multiprocessing.get_context("spawn"))
    # start every child and import the packages in it before taking work (as `nbar serve` warms its pool)
    for future in [pool.schedule(jobs.ping, args=(0.2,)) for _ in range(threads)]:
        future.result(timeout=120)
    _STATE = _State(WorkerStore(settings.jobs_url, settings.jobs_ttl_s), pool, Caps.of(settings), settings.job_timeout_s)
    worker = dramatiq.Worker(actor.broker, worker_threads=threads, queues={QUEUE})
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    worker.start()
    print(f"nbar worker: {threads} threads on {QUEUE!r} at {settings.jobs_url}", file=sys.stderr, flush=True)
    try:
        while not stop.wait(settings.jobs_heartbeat_s / 4):
            actor.broker.do_qsize(QUEUE)  # a broker call is the heartbeat, also while every thread is busy
    finally:
        worker.stop(timeout=int(settings.shutdown_grace_s * 1000))
        pool.stop()
        pool.join(timeout=10)
    return 0
