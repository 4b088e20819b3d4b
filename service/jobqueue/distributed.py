"""The distributed job backend (`NBAR_JOBS_URL=redis://...`): records, chunks and answers live in
Redis, and each chunk is a message of Dramatiq's Redis broker that any `nbar worker` may take,
so any number of API replicas and workers on any machines share the jobs.

Why Dramatiq: a message is acknowledged only after its actor returns, and the messages of a
worker process whose heartbeat stops (killed, its machine gone) go back to the queue after a
heartbeat timeout we choose (`NBAR_JOBS_HEARTBEAT_S`), so a killed worker loses nothing. RQ
detects an abandoned job only 60 s after its last heartbeat (hard-wired) plus its maintenance
interval; Celery's Redis transport redelivers by a visibility timeout, which runs any longer
job twice; arq is asyncio-first and in limited maintenance.

Keys (`nbar:job:{id}` and below) expire `ttl_s` after the job finishes. The record is a hash of
JSON values; `:chunk:{k}` holds chunk k's items, `:out:{k}` its answer or lines, `:finished`
the chunks counted. Status changes are Lua scripts, so a chunk run twice (after its worker died
between storing and acknowledging) counts once, and a cancelled job stays cancelled.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator
from typing import Any

import orjson
import redis
import redis.asyncio

from . import work
from .records import JobRecord, JobStatus

PREFIX = "nbar:job:"
#: The Dramatiq queue of chunk messages.
QUEUE = "nbar"

#: KEYS: record. ARGV: started time, stage. queued -> running; returns the status.
START = """
local status = redis.call('hget', KEYS[1], 'status')
if status == '"queued"' then
  redis.call('hset', KEYS[1], 'status', '"running"', 'started', ARGV[1], 'stage', ARGV[2])
  return '"running"'
end
return status
"""

#: KEYS: record, out:k, finished. ARGV: k, answer, items, error (JSON or ""), now, ttl, prefix.
#: Stores chunk k's answer and counts it once; the last chunk finishes the job (done or
#: failed); nothing happens to a job no longer running. Returns the status.
FINISH = """
local status = redis.call('hget', KEYS[1], 'status')
if status ~= '"running"' then return status end
redis.call('set', KEYS[2], ARGV[2])
if redis.call('sadd', KEYS[3], ARGV[1]) == 1 then
  redis.call('hincrby', KEYS[1], 'done', tonumber(ARGV[3]))
  if ARGV[4] ~= '' then redis.call('hset', KEYS[1], 'error', ARGV[4]) end
end
local done = tonumber(redis.call('hget', KEYS[1], 'done'))
local total = tonumber(redis.call('hget', KEYS[1], 'total'))
if done >= total then
  local final = '"done"'
  if redis.call('hget', KEYS[1], 'error') ~= 'null' then final = '"failed"' end
  redis.call('hset', KEYS[1], 'status', final, 'finished', ARGV[5], 'stage', final)
  status = final
end
local chunks = tonumber(redis.call('hget', KEYS[1], 'chunks'))
local ttl = tonumber(ARGV[6])
redis.call('expire', KEYS[1], ttl)
redis.call('expire', KEYS[3], ttl)
for k = 0, chunks - 1 do
  redis.call('expire', ARGV[7] .. ':chunk:' .. k, ttl)
  redis.call('expire', ARGV[7] .. ':out:' .. k, ttl)
end
return status
"""

#: KEYS: record. ARGV: now, error JSON. running or queued -> failed (a chunk that cannot run).
FAIL = """
local status = redis.call('hget', KEYS[1], 'status')
if status == '"queued"' or status == '"running"' then
  redis.call('hset', KEYS[1], 'status', '"failed"', 'finished', ARGV[1], 'stage', '"failed"', 'error', ARGV[2])
  return '"failed"'
end
return status
"""

#: KEYS: record. ARGV: now. queued or running -> cancelled; returns the status.
CANCEL = """
local status = redis.call('hget', KEYS[1], 'status')
if status == '"queued"' or status == '"running"' then
  redis.call('hset', KEYS[1], 'status', '"cancelled"', 'finished', ARGV[1], 'stage', '"cancelled"')
  return '"cancelled"'
end
return status
"""


def key(job: str) -> str:
    return PREFIX + job


def _status(raw: bytes | None) -> str | None:
    """A status a script returned (JSON), or None when the record is gone (expired)."""
    return None if raw is None else orjson.loads(raw)


def encode(rec: JobRecord) -> dict[str, bytes]:
    return {name: orjson.dumps(value) for name, value in rec.fields().items()}


def decode(fields: dict[bytes, bytes]) -> JobRecord | None:
    if not fields or b"total" not in fields:
        return None
    return JobRecord(**{name.decode(): orjson.loads(value) for name, value in fields.items()})


class RedisJobs:
    """The API side: submit (the record created atomically, so two replicas given the same
    request make one job), read, cancel; the chunks go to the broker's queue."""

    def __init__(self, url: str, ttl_s: float, heartbeat_s: float) -> None:
        from . import broker

        self.redis = redis.asyncio.from_url(url)
        self.ttl_s = ttl_s
        self.actor = broker.chunk_actor(url, heartbeat_s)
        self.cancel_script = self.redis.register_script(CANCEL)

    async def submit(self, prepared: work.Prepared) -> JobRecord:
        rec = JobRecord(prepared.id, prepared.operation, prepared.item_operation, prepared.total, len(prepared.chunks),
                        prepared.chunk_size, created=time.time())
        if not await self.redis.hsetnx(key(rec.id), "id", orjson.dumps(rec.id)):
            existing = await self.get(rec.id)
            if existing is not None:
                return existing  # the same request, kept: one job
        # a generous expiry until it finishes (then `ttl_s` from then on): an abandoned job goes away
        keep = int(self.ttl_s + 7 * 86400)
        async with self.redis.pipeline(transaction=True) as pipe:
            pipe.hset(key(rec.id), mapping=encode(rec))  # type: ignore[arg-type]
            pipe.expire(key(rec.id), keep)
            for k, chunk in enumerate(prepared.chunks):
                pipe.set(f"{key(rec.id)}:chunk:{k}", chunk, ex=keep)
            await pipe.execute()
        await asyncio.to_thread(self._send, rec.id, len(prepared.chunks))
        return rec

    def _send(self, job: str, chunks: int) -> None:
        for k in range(chunks):
            self.actor.send(job, k)

    async def get(self, job: str) -> JobRecord | None:
        return decode(await self.redis.hgetall(key(job)))

    async def stored(self, job: str) -> tuple[bytes, bytes]:
        rec = await self.get(job)
        assert rec is not None, job
        first = await self.redis.get(f"{key(job)}:chunk:0") or b""
        outs = await self.redis.mget([f"{key(job)}:out:{k}" for k in range(rec.chunks)])
        return first, b"".join(x or b"" for x in outs)

    async def outputs_of(self, job: str) -> AsyncIterator[bytes]:
        """A finished job's answer or lines, chunk by chunk (one chunk in memory at a time)."""
        rec = await self.get(job)
        for k in range(0 if rec is None else rec.chunks):
            yield await self.redis.get(f"{key(job)}:out:{k}") or b""

    async def cancel(self, job: str) -> JobRecord | None:
        await self.cancel_script(keys=[key(job)], args=[orjson.dumps(time.time())])
        return await self.get(job)

    async def close(self) -> None:
        await self.redis.aclose()


class WorkerStore:
    """The worker side (synchronous): take a chunk, store its answer, watch for a cancel."""

    def __init__(self, url: str, ttl_s: float) -> None:
        self.redis = redis.Redis.from_url(url)
        self.ttl_s = ttl_s
        self.start_script = self.redis.register_script(START)
        self.finish_script = self.redis.register_script(FINISH)
        self.fail_script = self.redis.register_script(FAIL)

    def record(self, job: str) -> JobRecord | None:
        return decode(self.redis.hgetall(key(job)))  # type: ignore[arg-type]

    def start(self, rec: JobRecord) -> str | None:
        stage = "items" if rec.batch else rec.item_operation
        return _status(self.start_script(keys=[key(rec.id)], args=[orjson.dumps(time.time()), orjson.dumps(stage)]))

    def chunk(self, job: str, k: int) -> bytes | None:
        return self.redis.get(f"{key(job)}:chunk:{k}")  # type: ignore[return-value]

    def cancelled(self, job: str) -> bool:
        status = self.redis.hget(key(job), "status")
        return status is None or orjson.loads(status) == JobStatus.CANCELLED  # type: ignore[arg-type]

    def finish(self, rec: JobRecord, k: int, out: work.ChunkResult) -> str | None:
        items = min(rec.chunk_size, rec.total - k * rec.chunk_size)
        error: Any = b"" if out.error is None else orjson.dumps(out.error)
        return _status(self.finish_script(
            keys=[key(rec.id), f"{key(rec.id)}:out:{k}", f"{key(rec.id)}:finished"],
            args=[k, out.body, items, error, orjson.dumps(time.time()), int(self.ttl_s), key(rec.id)]))

    def fail(self, job: str, error: dict) -> None:
        self.fail_script(keys=[key(job)], args=[orjson.dumps(time.time()), orjson.dumps(error)])
        self.redis.expire(key(job), int(self.ttl_s))


__all__ = ["QUEUE", "RedisJobs", "WorkerStore"]
