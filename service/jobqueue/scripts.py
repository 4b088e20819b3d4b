"""A job in Redis, for both sides (the API's `distributed.RedisJobs` and `nbar worker`): its keys,
how its record is written, and the Lua scripts that change its status, so that a chunk run twice
(after its worker died between storing and acknowledging) counts once, two API replicas given
the same request make one job, and a cancelled job stays cancelled.

Keys, all under `nbar:job:{id}`: the record (a hash of JSON values), `:chunks` (hash: chunk k's
items), `:outs` (hash: chunk k's packed answer), `:finished` (set: the chunks counted). They
expire together: `ttl_s` (NBAR_JOBS_TTL_S) after the job finishes, is cancelled or fails; while
it is unfinished, `pending_s` (NBAR_JOBS_TTL_S + NBAR_JOB_TIMEOUT_S) after it was created or last
made progress, so a job nobody runs goes away.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import orjson

from service.jobqueue.records import JobRecord

PREFIX = "nbar:job:"


def keys(job: str) -> list[str]:
    """The record, chunks, outs and finished keys of `job`."""
    base = PREFIX + job
    return [base, base + ":chunks", base + ":outs", base + ":finished"]


def encode(rec: JobRecord) -> dict[str, bytes]:
    return {name: orjson.dumps(value) for name, value in rec.fields().items()}


def raw(value: bytes | str | None) -> bytes:
    """A value read from Redis as bytes (nothing for a missing one)."""
    return b"" if value is None else value.encode() if isinstance(value, str) else value


def decode(fields: Mapping[Any, Any]) -> tuple[JobRecord | None, int]:
    """The record and how many of its chunks were sent as messages (None when there is none)."""
    values = {raw(name).decode(): orjson.loads(value) for name, value in fields.items()}
    if "total" not in values:
        return None, 0
    sent = int(values.pop("sent", 0))
    return JobRecord(**values), sent


def status(raw: bytes | None) -> str | None:
    """A status a script returned (JSON), or None when the record is gone (expired)."""
    return None if raw is None else orjson.loads(raw)


_EXPIRE_ALL = """
local function expire_all(ttl)
  for i = 1, 4 do redis.call('expire', KEYS[i], ttl) end
end
"""

#: KEYS: the four. ARGV: pending_s, then the record's field/value pairs. Creates the record
#: unless it exists (1 if created, else 0).
CREATE = _EXPIRE_ALL + """
if redis.call('exists', KEYS[1]) == 1 then return 0 end
redis.call('hset', KEYS[1], unpack(ARGV, 2))
expire_all(tonumber(ARGV[1]))
return 1
"""

#: KEYS: the four. ARGV: started time, stage, pending_s. queued -> running; returns the status.
START = _EXPIRE_ALL + """
local status = redis.call('hget', KEYS[1], 'status')
if status == '"queued"' then
  redis.call('hset', KEYS[1], 'status', '"running"', 'started', ARGV[1], 'stage', ARGV[2])
  status = '"running"'
end
if status == '"running"' then expire_all(tonumber(ARGV[3])) end
return status
"""

#: KEYS: the four. ARGV: k, answer, items, error (JSON or ""), now, ttl, pending_s. Stores chunk
#: k's answer and counts it once; the last chunk finishes the job (done or failed); nothing
#: happens to a job no longer running. Returns the status.
FINISH = _EXPIRE_ALL + """
local status = redis.call('hget', KEYS[1], 'status')
if status ~= '"running"' then return status end
if redis.call('sadd', KEYS[4], ARGV[1]) == 1 then
  redis.call('hset', KEYS[3], ARGV[1], ARGV[2])
  redis.call('hincrby', KEYS[1], 'done', tonumber(ARGV[3]))
  if ARGV[4] ~= '' then redis.call('hset', KEYS[1], 'error', ARGV[4]) end
end
local done = tonumber(redis.call('hget', KEYS[1], 'done'))
local total = tonumber(redis.call('hget', KEYS[1], 'total'))
if done >= total then
  local final = '"done"'
  if redis.call('hget', KEYS[1], 'error') ~= 'null' then final = '"failed"' end
  redis.call('hset', KEYS[1], 'status', final, 'finished', ARGV[5], 'stage', final)
  expire_all(tonumber(ARGV[6]))
  return final
end
expire_all(tonumber(ARGV[7]))
return status
"""

#: KEYS: the four. ARGV: new status (JSON), now, ttl, error JSON or "". queued or running ->
#: failed or cancelled, every key then expiring `ttl`; returns the status.
END = _EXPIRE_ALL + """
local status = redis.call('hget', KEYS[1], 'status')
if status == '"queued"' or status == '"running"' then
  redis.call('hset', KEYS[1], 'status', ARGV[1], 'finished', ARGV[2], 'stage', ARGV[1])
  if ARGV[4] ~= '' then redis.call('hset', KEYS[1], 'error', ARGV[4]) end
  expire_all(tonumber(ARGV[3]))
  return ARGV[1]
end
return status
"""

__all__ = ["CREATE", "END", "FINISH", "PREFIX", "START", "decode", "encode", "keys", "raw", "status"]
