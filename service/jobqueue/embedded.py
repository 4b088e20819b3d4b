"""The embedded job backend (the default): records and answers in this process's memory, chunks
run in the service's own worker pool. `nbar serve` alone does all of it; nothing is shared
between replicas and nothing survives a restart (use `NBAR_JOBS_URL` for that).

Chunks run by the `policy`: at most `policy.AT_HAND` chunks per pool worker at a time (one
running, the next handed over); each is admitted to the pool whatever the wait (it counts as
work ahead of direct requests, which the wait bound may refuse, but is never refused itself) and
waits its turn in the pool's queue; a chunk whose worker dies runs again; cancelling a job
cancels its chunks' futures, which kills the workers running them (pebble), so the work stops
at once. Answers are kept packed (`packing`).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import AsyncIterator, Callable

from service.admission import Cost
from service.caps import Caps
from service.jobqueue import policy, work
from service.jobqueue.records import FINAL, JobRecord, JobStatus
from service.pool import ShuttingDown, TimedOut, WorkerDied, WorkerPool

log = logging.getLogger("nbar.jobs")


class EmbeddedJobs:
    """Jobs in memory, run by `pool()`; records are kept `ttl_s` after they finish; each chunk
    has `timeout_s` once a worker runs it."""

    backend = "embedded"

    def __init__(self, pool: Callable[[], WorkerPool], caps: Caps, ttl_s: float, timeout_s: float) -> None:
        self.pool, self.caps, self.ttl_s, self.timeout_s = pool, caps, ttl_s, timeout_s
        self.records: dict[str, JobRecord] = {}
        self.chunks: dict[str, list[bytes]] = {}
        self.outputs: dict[str, list[bytes]] = {}
        self.tasks: dict[str, asyncio.Task] = {}
        self.finished: dict[str, asyncio.Event] = {}
        self.expires: dict[str, float] = {}

    def _purge(self) -> None:
        now = time.time()
        for job in [j for j, t in self.expires.items() if t < now and self.records[j].status in FINAL]:
            for table in (self.records, self.chunks, self.outputs, self.expires, self.finished):
                table.pop(job, None)

    async def submit(self, prepared: work.Prepared) -> JobRecord:
        """The job of `prepared`: the kept one with its id, or a new one started now."""
        self._purge()
        if prepared.id in self.records:
            return self.records[prepared.id]
        rec = JobRecord(prepared.id, prepared.operation, prepared.item_operation, prepared.total, len(prepared.chunks),
                        prepared.chunk_size, created=time.time())
        self.records[rec.id] = rec
        self.chunks[rec.id] = prepared.chunks
        self.outputs[rec.id] = [b""] * len(prepared.chunks)
        self.finished[rec.id] = asyncio.Event()
        self.expires[rec.id] = rec.created + self.ttl_s
        self.tasks[rec.id] = asyncio.create_task(self._run(rec))
        return rec

    async def get(self, job: str) -> JobRecord | None:
        self._purge()
        return self.records.get(job)

    async def wait(self, job: str, seconds: float) -> JobRecord | None:
        """The record once the job has finished, or after `seconds` (a long poll)."""
        done = self.finished.get(job)
        if done is not None and seconds > 0:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(done.wait(), seconds)
        return await self.get(job)

    async def stored(self, job: str) -> tuple[bytes, bytes]:
        """A finished job's first chunk (its request, for a single job) and its answer (JSON)."""
        return self.chunks[job][0], await work.unpacked_off_loop(self.outputs[job][0])

    async def outputs_of(self, job: str) -> AsyncIterator[bytes]:
        """A finished job's lines, chunk by chunk (large chunks unpacked off the event loop)."""
        for out in list(self.outputs.get(job, ())):
            yield await work.unpacked_off_loop(out)

    async def cancel(self, job: str) -> JobRecord | None:
        rec = self.records.get(job)
        if rec is not None and rec.status not in FINAL:
            task = self.tasks.get(job)
            if task is not None:
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
        return rec

    async def ready(self) -> dict:
        return {"ready": True, "backend": self.backend}

    async def close(self) -> None:
        for job in list(self.tasks):
            await self.cancel(job)

    async def _chunk(self, rec: JobRecord, k: int, limit: asyncio.Semaphore) -> None:
        pool = self.pool()
        args = (rec.item_operation, self.chunks[rec.id][k], k * rec.chunk_size, rec.batch, self.caps)
        cost = Cost(f"job:{rec.item_operation}", policy.items_in(rec.total, rec.chunk_size, k))
        async with limit:
            deaths = 0
            while True:
                try:  # admitted whatever the wait: a chunk waits its turn in the pool's queue
                    out = await pool.run(self.timeout_s, work.run_chunk, *args, cost=cost, admit=False)
                    break
                except WorkerDied:
                    deaths += 1
                    if deaths > policy.RETRIES:
                        raise
        self.outputs[rec.id][k] = out.body
        rec.done += policy.items_in(rec.total, rec.chunk_size, k)
        if out.error is not None:
            rec.error = out.error

    async def _run(self, rec: JobRecord) -> None:
        rec.status, rec.started, rec.stage = JobStatus.RUNNING, time.time(), policy.running_stage(rec.batch, rec.item_operation)
        limit = asyncio.Semaphore(self.pool().workers * policy.AT_HAND)
        try:
            try:
                async with asyncio.TaskGroup() as group:  # one chunk failing for good stops the others
                    for k in range(rec.chunks):
                        group.create_task(self._chunk(rec, k, limit))
                rec.status = JobStatus.FAILED if rec.error is not None else JobStatus.DONE
            except* (TimedOut, WorkerDied, ShuttingDown) as failures:
                exc = failures.exceptions[0]
                rec.status = JobStatus.FAILED
                rec.error = (policy.timed_out(self.timeout_s) if isinstance(exc, TimedOut)
                             else policy.died() if isinstance(exc, WorkerDied) else policy.shut_down())
            except* Exception:  # noqa: BLE001 - a bug: the job fails rather than stay running forever
                log.exception("job %s failed", rec.id)
                rec.status, rec.error = JobStatus.FAILED, {"status": 500, "detail": "internal error"}
        except asyncio.CancelledError:
            rec.status = JobStatus.CANCELLED
        finally:
            rec.finished = time.time()
            rec.stage = str(rec.status)
            self.expires[rec.id] = rec.finished + self.ttl_s
            self.tasks.pop(rec.id, None)
            self.finished[rec.id].set()
