"""The embedded job backend (the default): records and answers in this process's memory, chunks
run in the service's own worker pool. `nbar serve` alone does all of it; nothing is shared
between replicas and nothing survives a restart (use `NBAR_JOBS_URL` for that).

At most one chunk per pool worker runs at a time, so jobs leave room for direct requests only
when the pool has a queue; a chunk whose worker dies is run again (up to `RETRIES` times), so a
killed worker loses nothing; cancelling a job cancels its chunks' futures, which kills the
workers running them (pebble), so the work stops at once.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator, Callable

from ..caps import Caps
from ..workers import Overloaded, ShuttingDown, TimedOut, WorkerDied, WorkerPool
from . import work
from .records import FINAL, JobRecord, JobStatus

#: Runs of one chunk after its worker died before the job fails.
RETRIES = 3


class EmbeddedJobs:
    """Jobs in memory, run by `pool()`; records are kept `ttl_s` after they finish; each chunk
    has `timeout_s` once a worker runs it."""

    def __init__(self, pool: Callable[[], WorkerPool], caps: Caps, ttl_s: float, timeout_s: float) -> None:
        self.pool, self.caps, self.ttl_s, self.timeout_s = pool, caps, ttl_s, timeout_s
        self.records: dict[str, JobRecord] = {}
        self.chunks: dict[str, list[bytes]] = {}
        self.outputs: dict[str, list[bytes]] = {}
        self.tasks: dict[str, asyncio.Task] = {}
        self.expires: dict[str, float] = {}

    def _purge(self) -> None:
        now = time.time()
        for job in [j for j, t in self.expires.items() if t < now and self.records[j].status in FINAL]:
            for table in (self.records, self.chunks, self.outputs, self.expires):
                table.pop(job, None)  # type: ignore[attr-defined]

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
        self.expires[rec.id] = rec.created + self.ttl_s
        self.tasks[rec.id] = asyncio.create_task(self._run(rec))
        return rec

    async def get(self, job: str) -> JobRecord | None:
        self._purge()
        return self.records.get(job)

    async def stored(self, job: str) -> tuple[bytes, bytes]:
        """A finished job's first chunk (its request, for a single job) and its answer or lines."""
        return self.chunks[job][0], b"".join(self.outputs[job])

    async def outputs_of(self, job: str) -> AsyncIterator[bytes]:
        """A finished job's answer or lines, chunk by chunk."""
        for out in self.outputs[job]:
            yield out

    async def cancel(self, job: str) -> JobRecord | None:
        rec = self.records.get(job)
        if rec is not None and rec.status not in FINAL:
            task = self.tasks.get(job)
            if task is not None:
                task.cancel()
                try:
                    await task
                except asyncio.CancelledError:
                    pass
        return rec

    async def close(self) -> None:
        for job in list(self.tasks):
            await self.cancel(job)

    async def _chunk(self, rec: JobRecord, k: int, limit: asyncio.Semaphore) -> None:
        pool = self.pool()
        async with limit:
            for attempt in range(RETRIES + 1):
                try:
                    out = await pool.run(self.timeout_s, work.run_chunk, rec.item_operation, self.chunks[rec.id][k],
                                         k * rec.chunk_size, rec.batch, self.caps)
                    break
                except Overloaded:  # direct requests hold every slot: wait for one
                    await asyncio.sleep(0.1)
                except WorkerDied:
                    if attempt == RETRIES:
                        raise
        self.outputs[rec.id][k] = out.body
        rec.done += min(rec.chunk_size, rec.total - k * rec.chunk_size)
        if out.error is not None:
            rec.error = out.error

    async def _run(self, rec: JobRecord) -> None:
        rec.status, rec.started, rec.stage = JobStatus.RUNNING, time.time(), "items" if rec.batch else rec.item_operation
        limit = asyncio.Semaphore(self.pool().workers)
        try:
            try:
                async with asyncio.TaskGroup() as group:  # one chunk failing for good stops the others
                    for k in range(rec.chunks):
                        group.create_task(self._chunk(rec, k, limit))
                rec.status = JobStatus.FAILED if rec.error is not None else JobStatus.DONE
            except* (TimedOut, WorkerDied, ShuttingDown) as failures:
                exc = failures.exceptions[0]
                rec.status = JobStatus.FAILED
                rec.error = {"status": 504 if isinstance(exc, TimedOut) else 503, "detail": _why(exc, self.timeout_s)}
        except asyncio.CancelledError:
            rec.status = JobStatus.CANCELLED
        finally:
            rec.finished = time.time()
            rec.stage = str(rec.status)
            self.expires[rec.id] = rec.finished + self.ttl_s
            self.tasks.pop(rec.id, None)


def _why(exc: Exception, timeout_s: float) -> str:
    if isinstance(exc, TimedOut):
        return f"a chunk ran longer than {timeout_s:g} s (NBAR_JOB_TIMEOUT_S); its work was stopped"
    if isinstance(exc, WorkerDied):
        return f"the workers running a chunk died {RETRIES + 1} times"
    return "the service shut down while the job ran"
