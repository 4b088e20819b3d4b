"""Redis for the distributed jobs, one statement for the API and `nbar worker`: the clients and
their time-outs, the Dramatiq broker, chunk messages sent by the actor's name (so the API
process never imports the worker), and what an outage means on each side.

- The API (`unavailable`): a Redis that does not answer within `SOCKET_TIMEOUT_S`, or refuses
  the connection, is `JobsUnavailable`, answered 503 with `Retry-After`, within a few seconds
  and never a 500 or a hang.
- A worker (`persist`): its own calls wait for Redis with a growing pause, up to
  `outage_s` (NBAR_JOBS_OUTAGE_S), so a chunk that finishes during an outage is stored once
  Redis is back; Dramatiq's consumers reconnect by themselves and retry their acknowledgements.

Why Dramatiq: a message is acknowledged only after its actor returns, and the messages of a
worker whose heartbeat stops go back to the queue after a timeout we choose
(`NBAR_JOBS_HEARTBEAT_S`), so a killed worker loses nothing. RQ detects an abandoned job only
60 s after its last heartbeat (hard-wired); Celery's Redis transport redelivers by a visibility
timeout, which runs any longer job twice; arq is asyncio-first and in limited maintenance.
"""

from __future__ import annotations

import contextlib
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

import dramatiq
import redis
import redis.asyncio
from dramatiq.brokers.redis import RedisBroker
from dramatiq.middleware import Retries
from redis.backoff import ExponentialBackoff, NoBackoff
from redis.retry import Retry

#: The Dramatiq queue of chunk messages, and the actor that `nbar worker` declares on it.
QUEUE = "nbar"
ACTOR = "nbar_chunk"
NAMESPACE = "nbar-dramatiq"
#: Seconds to connect, and to wait for any one answer, before Redis counts as unreachable.
CONNECT_TIMEOUT_S = 1.0
SOCKET_TIMEOUT_S = 1.5
#: Maintenance (requeueing dead workers' messages) on every broker call, out of a million.
MAINTENANCE_CHANCE = 1_000_000
#: What a client that cannot reach Redis raises.
OUTAGE = (redis.ConnectionError, redis.TimeoutError, dramatiq.errors.BrokerConnectionError)
#: Seconds a client is asked to wait before it tries again.
RETRY_AFTER_S = 2

T = TypeVar("T")


class JobsUnavailable(Exception):
    """Redis cannot be reached now: the jobs endpoints answer 503 with `Retry-After`."""


def _options() -> dict:
    # one quick retry (50 ms) of a dropped connection, then the error: within about 3 s in all
    return {"socket_connect_timeout": CONNECT_TIMEOUT_S, "socket_timeout": SOCKET_TIMEOUT_S,
            "retry": Retry(ExponentialBackoff(cap=0.2, base=0.05), 1), "retry_on_timeout": False}


def sync_client(url: str) -> redis.Redis:
    return redis.Redis.from_url(url, **_options())


def async_client(url: str) -> redis.asyncio.Redis:
    from redis.asyncio.retry import Retry as AsyncRetry

    options = {**_options(), "retry": AsyncRetry(ExponentialBackoff(cap=0.2, base=0.05), 1)}
    return redis.asyncio.Redis.from_url(url, **options)


class Broker(RedisBroker):
    """Dramatiq's Redis broker that notes when one of its calls could not reach Redis (`lost`),
    so that `renew` can give it a new identity once Redis is back.

    Why: Dramatiq's fetch is a script that moves messages from the queue into this worker's
    acknowledgement set and then replies with them. When Redis goes away after the script ran
    but before its reply arrived, the messages sit in that set and no thread of the worker holds
    them; Dramatiq requeues a set only when its worker's heartbeat stops, which for a live worker
    is never. Under a new identity the old one's heartbeat stops, so after `heartbeat_s` every
    message left in its set goes back to the queue: the lost ones run, and those this worker
    still ran (their acknowledgements now go to the new set, where they are not) run again and
    find their chunk already counted (`scripts.FINISH` counts a chunk once)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.lost = threading.Event()

    def _dispatch(self, command: str) -> Callable[..., Any]:
        call = super()._dispatch(command)

        def dispatch(*args: Any) -> Any:
            try:
                return call(*args)
            except OUTAGE:
                self.lost.set()
                raise

        return dispatch

    def renew(self) -> bool:
        """After a call that could not reach Redis: take a new identity (True), else nothing."""
        if not self.lost.is_set():
            return False
        self.lost.clear()
        self.broker_id = str(uuid.uuid4())
        return True


def make_broker(url: str, heartbeat_s: float, consumer: bool = False) -> Broker:
    """Dramatiq's Redis broker: one message per chunk, never retried by Dramatiq (the chunk's
    runner records every failure itself); a dead worker's messages come back after `heartbeat_s`
    without its heartbeat, and every broker call may do that maintenance. A `consumer`'s (`nbar
    worker`'s) client does not retry a call on a dropped connection: a fetch script that ran and
    lost its reply must surface as an error (`Broker.lost`), not run again and leave its first
    messages behind. (The API's retries once: an enqueue run twice sends a chunk twice, which
    counts once.)"""
    client = redis.Redis.from_url(url, **{**_options(), "retry": Retry(NoBackoff(), 0)}) if consumer else sync_client(url)
    return Broker(client=client, namespace=NAMESPACE, heartbeat_timeout=int(heartbeat_s * 1000),
                  maintenance_chance=MAINTENANCE_CHANCE, middleware=[Retries(max_retries=0)])


def send_chunks(broker: RedisBroker, job: str, chunks: range) -> None:
    """One `ACTOR(job, k)` message per chunk k, sent by name (no actor is declared here)."""
    broker.declare_queue(QUEUE)
    for k in chunks:
        broker.enqueue(dramatiq.Message(queue_name=QUEUE, actor_name=ACTOR, args=(job, k), kwargs={}, options={}))


@contextlib.contextmanager
def unavailable() -> Iterator[None]:
    """Turn an unreachable Redis into `JobsUnavailable` (the API side)."""
    try:
        yield
    except OUTAGE as exc:
        raise JobsUnavailable(f"the jobs' Redis cannot be reached ({type(exc).__name__}); retry shortly") from None


def persist(call: Callable[[], T], outage_s: float, sleep: Callable[[float], None] = time.sleep) -> T:
    """`call()`, tried again with a growing pause (50 ms to 2 s) while Redis is unreachable, for
    up to `outage_s`; then the outage's error (the worker side)."""
    deadline, pause = time.monotonic() + outage_s, 0.05
    while True:
        try:
            return call()
        except OUTAGE:
            if time.monotonic() + pause > deadline:
                raise
            sleep(pause)
            pause = min(2 * pause, 2.0)


__all__ = ["ACTOR", "QUEUE", "RETRY_AFTER_S", "Broker", "JobsUnavailable", "async_client", "make_broker", "persist", "send_chunks",
           "sync_client", "unavailable"]
