"""`nbar worker`: takes chunk messages from Redis (Dramatiq) and runs each in a child process, so
that a cancel (the job's status in Redis, looked at every `policy.CANCEL_POLL_S`) stops the work
at once by killing that child, and a child that dies is replaced (`policy`). The children die
with the worker (PR_SET_PDEATHSIG), so a killed worker leaves nothing computing; its
unacknowledged messages go back to the queue once its heartbeat (sent every quarter of
NBAR_JOBS_HEARTBEAT_S, also while every thread is busy) stops. SIGTERM stops taking messages
and lets running chunks end.

Each child has its next chunk at hand (`policy.AT_HAND` Dramatiq threads per child): while it
runs one chunk, another thread has fetched the next and queued it in the pool, so the child
starts it as soon as it ends the other.

Redis may go away for a while: the worker stays up, its own calls wait for Redis
(`connection.persist`, up to NBAR_JOBS_OUTAGE_S), so a chunk finished during an outage is
stored once Redis is back, and Dramatiq's consumers reconnect by themselves. Once Redis answers
again the worker takes a new identity (`connection.Broker`), so that a message whose fetch lost
its reply in the outage goes back to the queue after NBAR_JOBS_HEARTBEAT_S.
"""

from __future__ import annotations

import concurrent.futures
import ctypes
import logging
import multiprocessing
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import orjson
import pebble

from service.caps import Caps
from service.endpoints import answers
from service.jobqueue import connection, policy, scripts, work
from service.jobqueue.records import FINAL, JobRecord, JobStatus
from service.settings import Settings

PR_SET_PDEATHSIG = 1
#: The longest a worker's consumer sleeps between two looks at the queue when it found nothing
#: (dramatiq's `worker_timeout`; its own default, 1 s, left a worker idle for up to a second
#: between chunks once its prefetch was full, and at the start of a batch).
IDLE_POLL_MS = 20
T = TypeVar("T")
log = logging.getLogger("nbar.worker")


class WorkerStore:
    """The worker side of a job in Redis (synchronous): take a chunk, store its answer, look for
    a cancel; every call waits out an outage of up to `outage_s`."""

    def __init__(self, url: str, ttl_s: float, timeout_s: float, outage_s: float) -> None:
        self.redis = connection.sync_client(url)
        self.ttl_s, self.pending_s, self.outage_s = int(ttl_s), int(ttl_s + timeout_s), outage_s
        self.start_script = self.redis.register_script(scripts.START)
        self.finish_script = self.redis.register_script(scripts.FINISH)
        self.end_script = self.redis.register_script(scripts.END)

    def _persist(self, call: Callable[[], T]) -> T:
        return connection.persist(call, self.outage_s)

    def record(self, job: str) -> JobRecord | None:
        return scripts.decode(self._persist(lambda: dict(self.redis.hgetall(scripts.keys(job)[0]))))[0]

    def start(self, rec: JobRecord) -> str | None:
        args: list[Any] = [orjson.dumps(time.time()), orjson.dumps(policy.running_stage(rec.batch, rec.item_operation)), self.pending_s]
        return scripts.status(self._persist(lambda: self.start_script(keys=scripts.keys(rec.id), args=args)))

    def chunk(self, job: str, k: int) -> bytes | None:
        """Chunk k's items, or None when it expired or was already counted (a message sent twice)."""
        keys = scripts.keys(job)
        if self._persist(lambda: self.redis.sismember(keys[3], str(k))):
            return None
        payload = self._persist(lambda: self.redis.hget(keys[1], str(k)))
        return None if payload is None else scripts.raw(payload)

    def cancelled(self, job: str) -> bool:
        """Whether the job was cancelled (or is gone); False while Redis cannot tell (keep working)."""
        try:
            raw = self.redis.hget(scripts.keys(job)[0], "status")
        except connection.OUTAGE:
            return False
        return raw is None or orjson.loads(raw) == JobStatus.CANCELLED

    def finish(self, rec: JobRecord, k: int, out: work.ChunkResult) -> str | None:
        error = b"" if out.error is None else orjson.dumps(out.error)
        args: list[Any] = [k, out.body, policy.items_in(rec.total, rec.chunk_size, k), error, orjson.dumps(time.time()), self.ttl_s,
                self.pending_s]
        return scripts.status(self._persist(lambda: self.finish_script(keys=scripts.keys(rec.id), args=args)))

    def fail(self, job: str, error: dict) -> None:
        args: list[Any] = [orjson.dumps(JobStatus.FAILED), orjson.dumps(time.time()), self.ttl_s, orjson.dumps(error)]
        self._persist(lambda: self.end_script(keys=scripts.keys(job), args=args))


@dataclass
class _State:
    store: WorkerStore
    pool: pebble.ProcessPool
    caps: Caps
    timeout_s: float


_STATE: _State | None = None


def _child_init(refine_cache_size: int, refine_cache_bytes: int, refine_step_bytes: int) -> None:
    """A child's initializer: die with the worker (Linux), and the worker settings."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):  # not Linux: the child ends when its pipe breaks instead
        pass
    answers.configure_worker(refine_cache_size, refine_cache_bytes, refine_step_bytes)


def _run(state: _State, rec: JobRecord, payload: bytes, k: int) -> work.ChunkResult | None:
    """Chunk k's result, or None when the job was cancelled (its child killed) or failed."""
    deaths = 0
    while True:
        future = state.pool.schedule(work.run_chunk, args=(rec.item_operation, payload, k * rec.chunk_size, rec.batch,
                                                           state.caps), timeout=state.timeout_s)
        while not future.done():
            concurrent.futures.wait([future], timeout=policy.CANCEL_POLL_S)
            if not future.done() and state.store.cancelled(rec.id):
                future.cancel()  # pebble kills the child running it
                return None
        try:
            return future.result()
        except TimeoutError:
            state.store.fail(rec.id, policy.timed_out(state.timeout_s))
            return None
        except pebble.ProcessExpired:  # the child died (out of memory, killed): run the chunk again
            deaths += 1
            if deaths > policy.RETRIES:
                state.store.fail(rec.id, policy.died())
                return None


def run_chunk_message(job: str, k: int) -> None:
    """The actor: run chunk `k` of `job` unless the job is gone, finished or cancelled, or the
    chunk was already counted."""
    state = _STATE
    if state is None:  # pragma: no cover - only `main` runs actors
        raise RuntimeError("chunk messages run in `nbar worker`")
    rec = state.store.record(job)
    if rec is None or rec.status in FINAL or state.store.start(rec) != JobStatus.RUNNING:
        return
    payload = state.store.chunk(job, k)
    if payload is None:
        return
    out = _run(state, rec, payload, k)
    if out is not None:
        state.store.finish(rec, k, out)


def _heartbeat(broker: connection.Broker) -> None:
    """One broker call (the heartbeat, also while every thread is busy); an outage is waited out,
    and once Redis answers after one the broker takes a new identity (`connection.Broker`)."""
    try:
        broker.do_qsize(connection.QUEUE)
    except connection.OUTAGE as exc:
        log.warning("Redis cannot be reached (%s); waiting for it", type(exc).__name__)
        return
    if broker.renew():
        log.warning("Redis is back: this worker takes a new identity; messages left in the old one's acknowledgement set "
                    "go back to the queue in NBAR_JOBS_HEARTBEAT_S")


def main(threads: int | None = None) -> int:
    """Run until SIGTERM or SIGINT; `threads` chunks at a time (default NBAR_WORKERS), each
    child process with its next chunk at hand (`policy.AT_HAND`)."""
    global _STATE
    settings = Settings()
    if not settings.jobs_url:
        print("nbar worker: set NBAR_JOBS_URL=redis://host:port/db (the API's too)", file=sys.stderr)
        return 2
    threads = threads or settings.workers
    import dramatiq

    broker = connection.make_broker(settings.jobs_url, settings.jobs_heartbeat_s, consumer=True)
    dramatiq.actor(broker=broker, actor_name=connection.ACTOR, queue_name=connection.QUEUE, max_retries=0)(run_chunk_message)
    pool = pebble.ProcessPool(max_workers=threads, initializer=_child_init, initargs=answers.worker_args(settings),
                              context=multiprocessing.get_context("spawn"))
    # start every child and import the packages in it before taking work (as `nbar serve` warms its pool)
    for future in [pool.schedule(answers.ping, args=(0.2,)) for _ in range(threads)]:
        future.result(timeout=120)
    _STATE = _State(WorkerStore(settings.jobs_url, settings.jobs_ttl_s, settings.job_timeout_s, settings.jobs_outage_s),
                    pool, Caps.of(settings), settings.job_timeout_s)
    # a thread per chunk at hand: while a child runs one chunk, its next is fetched and waits in pebble's queue
    worker = dramatiq.Worker(broker, worker_threads=threads * policy.AT_HAND, queues={connection.QUEUE},
                             worker_timeout=IDLE_POLL_MS)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    worker.start()
    print(f"nbar worker: {threads} threads on {connection.QUEUE!r} at {settings.jobs_url}", file=sys.stderr, flush=True)
    try:
        while not stop.wait(settings.jobs_heartbeat_s / 4):
            _heartbeat(broker)
    finally:
        worker.stop(timeout=int(settings.shutdown_grace_s * 1000))
        pool.stop()
        pool.join(timeout=10)
    return 0
