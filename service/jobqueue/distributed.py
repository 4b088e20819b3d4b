"""The distributed job backend, API side (`NBAR_JOBS_URL=redis://...`): records, chunks and
answers live in Redis (`scripts`), and each chunk is a Dramatiq message that any `nbar worker`
may take, so any number of API replicas and workers on any machines share the jobs.

Every call that cannot reach Redis raises `connection.JobsUnavailable` (503 with Retry-After)
within a few seconds. A submission writes its chunks, then creates the record atomically (so
of two replicas given the same request one creates it and sends the messages, the other returns
it), then sends the messages and notes that it did: a submission cut off by an outage before
that is sent again when the same request comes back.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator

import orjson

from service.jobqueue import connection, scripts, work
from service.jobqueue.records import FINAL, JobRecord, JobStatus

#: Seconds after which a record whose messages were not all sent has them sent again by a
#: submission of the same request (a replica that is sending them now is given this long).
RESEND_AFTER_S = 5.0
#: The long poll's first and largest pause between two looks at a job's status (one HGETALL each:
#: a waiting client costs Redis at most 50 a second, and learns of the end within 20 ms).
POLL_FIRST_S, POLL_MAX_S = 0.002, 0.02


class RedisJobs:
    """The API side: submit, read, wait for, cancel; the chunks go to the broker's queue."""

    backend = "redis"

    def __init__(self, url: str, ttl_s: float, timeout_s: float, heartbeat_s: float) -> None:
        self.redis = connection.async_client(url)
        self.ttl_s, self.pending_s = int(ttl_s), int(ttl_s + timeout_s)
        self.broker = connection.make_broker(url, heartbeat_s)
        self.create = self.redis.register_script(scripts.CREATE)
        self.end = self.redis.register_script(scripts.END)

    async def _record(self, job: str) -> tuple[JobRecord | None, int]:
        with connection.unavailable():
            return scripts.decode(await self.redis.hgetall(scripts.keys(job)[0]))

    async def submit(self, prepared: work.Prepared) -> JobRecord:
        rec = JobRecord(prepared.id, prepared.operation, prepared.item_operation, prepared.total, len(prepared.chunks),
                        prepared.chunk_size, created=time.time())
        keys = scripts.keys(rec.id)
        fields = [x for pair in scripts.encode(rec).items() for x in pair]
        with connection.unavailable():
            async with self.redis.pipeline(transaction=False) as pipe:  # the same id, the same chunks: safe twice
                for k, chunk in enumerate(prepared.chunks):
                    pipe.hset(keys[1], str(k), chunk)
                pipe.expire(keys[1], self.pending_s)
                await pipe.execute()
            created = await self.create(keys=keys, args=[self.pending_s, *fields])
        if not created:
            existing, sent = await self._record(rec.id)
            if existing is None:
                return await self.submit(prepared)  # expired between the two calls
            if sent < existing.chunks and existing.status not in FINAL and time.time() - existing.created > RESEND_AFTER_S:
                await self._send(existing)
            return existing
        await self._send(rec)
        return rec

    async def _send(self, rec: JobRecord) -> None:
        with connection.unavailable():
            await asyncio.to_thread(connection.send_chunks, self.broker, rec.id, range(rec.chunks))
            await self.redis.hset(scripts.keys(rec.id)[0], "sent", rec.chunks)

    async def get(self, job: str) -> JobRecord | None:
        return (await self._record(job))[0]

    async def wait(self, job: str, seconds: float) -> JobRecord | None:
        """The record once the job has finished, or after `seconds` (a long poll)."""
        deadline, pause = time.monotonic() + seconds, POLL_FIRST_S
        while True:
            rec = await self.get(job)
            if rec is None or rec.status in FINAL or time.monotonic() + pause > deadline:
                return rec
            await asyncio.sleep(pause)
            pause = min(1.5 * pause, POLL_MAX_S)

    async def stored(self, job: str) -> tuple[bytes, bytes]:
        """A finished job's first chunk (its request, for a single job) and its answer (JSON)."""
        keys = scripts.keys(job)
        with connection.unavailable():
            first, out = await self.redis.hget(keys[1], "0"), await self.redis.hget(keys[2], "0")
        return scripts.raw(first), await work.unpacked_off_loop(scripts.raw(out))

    async def outputs_of(self, job: str) -> AsyncIterator[bytes]:
        """A finished job's lines, chunk by chunk (one chunk in memory at a time)."""
        rec = await self.get(job)
        outs = scripts.keys(job)[2]
        for k in range(0 if rec is None else rec.chunks):
            with connection.unavailable():
                out = await self.redis.hget(outs, str(k))
            yield await work.unpacked_off_loop(scripts.raw(out))

    async def cancel(self, job: str) -> JobRecord | None:
        with connection.unavailable():
            await self.end(keys=scripts.keys(job), args=[orjson.dumps(JobStatus.CANCELLED), orjson.dumps(time.time()),
                                                         self.ttl_s, ""])
        return await self.get(job)

    async def ready(self) -> dict:
        """Whether Redis answers now (the jobs can be served)."""
        try:
            with connection.unavailable():
                await self.redis.ping()
            return {"ready": True, "backend": self.backend}
        except connection.JobsUnavailable as exc:
            return {"ready": False, "backend": self.backend, "detail": str(exc)}

    async def close(self) -> None:
        await self.redis.aclose()
        self.broker.close()


__all__ = ["RedisJobs"]
