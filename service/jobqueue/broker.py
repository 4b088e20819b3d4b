"""Dramatiq's Redis broker and the chunk actor, the same for the API (which sends chunk
messages) and `nbar worker` (which runs them): one message per chunk, never retried by Dramatiq
(the actor records every failure itself); a dead worker's messages come back after
`heartbeat_s` without its heartbeat, and every broker call may do that maintenance."""

from __future__ import annotations

from functools import lru_cache

import dramatiq
from dramatiq.brokers.redis import RedisBroker
from dramatiq.middleware import Retries

from .distributed import QUEUE

#: Maintenance (requeueing dead workers' messages) on every broker call, out of a million.
MAINTENANCE_CHANCE = 1_000_000


def make_broker(url: str, heartbeat_s: float) -> RedisBroker:
    return RedisBroker(url=url, namespace="nbar-dramatiq", heartbeat_timeout=int(heartbeat_s * 1000),
                       maintenance_chance=MAINTENANCE_CHANCE, middleware=[Retries(max_retries=0)])


@lru_cache(maxsize=4)
def chunk_actor(url: str, heartbeat_s: float) -> dramatiq.Actor:
    """The actor `nbar_chunk(job, k)` on the broker of `url` (one per process and URL)."""
    from .worker import run_chunk_message

    return dramatiq.actor(run_chunk_message, broker=make_broker(url, heartbeat_s), actor_name="nbar_chunk",
                          queue_name=QUEUE, max_retries=0)
