"""Jobs with the real thing: a `redis-server` of its own on a free port, two API processes and two
`nbar worker`s (NBAR_JOBS_URL). A batch is submitted to one API and followed on the other, a
worker is killed in the middle, and every item's answer must equal the direct call's; cancel
and progress work across processes; the same request on both APIs is one job. Redis itself is
killed in the middle of a batch and started again seconds later (with AOF, as
docker/compose.yaml runs it): the jobs endpoints answer 503 meanwhile, the synchronous ones
200, the worker stays up, and the batch finishes with every item once; a chunk whose fetch lost its
reply with Redis runs once Redis is back, and the worker's broker never runs a dropped call
twice. The embedded default is tested the same way without Redis (a pool worker killed
mid-batch).

Without `redis-server` (Debian's redis-server) the Redis tests skip, unless
NBAR_REQUIRE_REDIS=1 (as `.ci/run` sets), where they fail instead.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time

import httpx
import numpy as np
import orjson
import pytest

from planner.random import random_problem
from service.caps import Caps
from service.cli.client import Client
from service.endpoints.answers import request_job
from service.launch import free_port, in_group, nbar, start, start_redis, start_worker, stop, workers
from service.settings import Settings
from tests.test_faults import SLOW_ENV

REDIS = shutil.which("redis-server")
if REDIS is None and os.environ.get("NBAR_REQUIRE_REDIS") == "1":
    raise RuntimeError("NBAR_REQUIRE_REDIS=1 but there is no redis-server (apt-get install redis-server)")
needs_redis = pytest.mark.skipif(REDIS is None, reason="no redis-server (apt-get install redis-server)")

#: Seconds without a worker's heartbeat before its chunks run elsewhere (short for the test).
HEARTBEAT_S = "2"
ITEMS = 120


def _items() -> list[dict]:
    """Plans of 100-link linkages, about 45 ms each: the batch runs for a few seconds."""
    rng = np.random.default_rng(2026)
    out = []
    for _ in range(ITEMS):
        p = random_problem(100, "connected", rng)
        out.append({"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist(), "max_step": 0.01})
    return out


def _comparable(answer: dict) -> dict:
    answer.get("stats", {}).pop("seconds", None)
    return answer


def _direct(items: list[dict]) -> list[dict]:
    caps = Caps.of(Settings())
    return [_comparable(orjson.loads(request_job("plan", orjson.dumps(item), "json", caps).body)) for item in items]


def _worker(url: str) -> subprocess.Popen:
    return start_worker(url, 1, {"NBAR_JOBS_HEARTBEAT_S": HEARTBEAT_S, **SLOW_ENV})


@pytest.fixture(scope="module")
def cluster(redis_url):
    """Two APIs and two workers on one Redis: (api urls, worker processes)."""
    env = {"NBAR_JOBS_URL": redis_url, "NBAR_BATCH_CHUNK_ITEMS": "5", "NBAR_JOBS_HEARTBEAT_S": HEARTBEAT_S, **SLOW_ENV}
    ports = [free_port(), free_port()]
    apis = [start([nbar(), "serve", "--port", str(p), "--workers", "1"], p, env=env) for p in ports]
    procs = [_worker(redis_url), _worker(redis_url)]
    try:
        yield [f"http://127.0.0.1:{p}" for p in ports], procs
    finally:
        for api in apis:
            stop(api)
        for proc in procs:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
                proc.wait(30)


def _kill_worker(proc: subprocess.Popen) -> None:
    """SIGKILL to the worker process only; its children die with it (PR_SET_PDEATHSIG), so none
    of its process group is left computing."""
    assert len(in_group(proc.pid)) >= 2  # the worker and its child
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)
    deadline = time.monotonic() + 5
    while in_group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert in_group(proc.pid) == []


@needs_redis
def test_a_batch_survives_a_killed_worker_and_equals_the_direct_answers(cluster, redis_url):
    (api1, api2), procs = cluster
    items = _items()
    one, two = Client(api1), Client(api2)
    job = one.submit("batch", {"operation": "plan", "items": items})
    assert two.submit("batch", {"operation": "plan", "items": items}) == job  # one job across replicas
    deadline = time.monotonic() + 60
    while two.status(job)["progress"]["done"] < 10 and time.monotonic() < deadline:
        time.sleep(0.05)
    st = two.status(job)
    assert st["status"] == "running" and 10 <= st["progress"]["done"] < ITEMS and st["progress"]["stage"] == "items"
    _kill_worker(procs[0])
    killed_at = time.monotonic()
    two.wait(job)
    lines = [orjson.loads(x) for x in one.result(job, "ndjson").splitlines()]
    assert [x["index"] for x in lines] == list(range(ITEMS)) and all(x["status"] == 200 for x in lines)
    assert [_comparable(x["answer"]) for x in lines] == _direct(items)
    assert time.monotonic() - killed_at < 60
    procs[0] = _worker(redis_url)  # back to two workers for the next test


@needs_redis
def test_cancel_and_progress_work_across_processes(cluster, slow_body):
    (api1, api2), procs = cluster
    slow = {**slow_body, "time_limit_s": 60}
    one, two = Client(api1), Client(api2)
    job = one.submit("refine", slow)
    deadline = time.monotonic() + 30
    while two.status(job)["status"] != "running" and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    began = time.monotonic()
    assert two.cancel(job)["status"] == "cancelled"
    assert one.status(job)["status"] == "cancelled" and time.monotonic() - began < 1.0
    # the cancelled work stopped: both workers take new work at once
    p = random_problem(6, "connected", np.random.default_rng(1))
    quick = {"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist()}
    began = time.monotonic()
    done = [one.submit("plan", {**quick, "max_step": 0.05 - 0.001 * k}) for k in range(4)]
    for k in done:
        one.wait(k)
    assert time.monotonic() - began < 20
    assert all(proc.poll() is None for proc in procs)


def test_the_embedded_default_survives_a_killed_pool_worker(tmp_path):
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port), "--workers", "2"], port, env={"NBAR_BATCH_CHUNK_ITEMS": "5"})
    try:
        items = _items()[:60]
        client = Client(f"http://127.0.0.1:{port}")
        job = client.submit("batch", {"operation": "plan", "items": items})
        deadline = time.monotonic() + 60
        while client.status(job)["progress"]["done"] < 10 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert client.status(job)["status"] == "running"
        os.kill(workers(proc.pid)[0], signal.SIGKILL)
        client.wait(job)
        lines = [orjson.loads(x) for x in client.result(job, "ndjson").splitlines()]
        assert all(x["status"] == 200 for x in lines)
        assert [_comparable(x["answer"]) for x in lines] == _direct(items)
        # `nbar batch --url` submits the same batch (the same job) and writes its lines
        f = tmp_path / "items.json"
        f.write_text(orjson.dumps(items).decode())
        out = subprocess.run([nbar(), "batch", str(f), "--url", f"http://127.0.0.1:{port}", "-o", str(tmp_path / "out.ndjson")],
                             capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr[-500:]
        assert [orjson.loads(x) for x in (tmp_path / "out.ndjson").read_bytes().splitlines()] == \
            [orjson.loads(x) for x in client.result(job, "ndjson").splitlines()]
    finally:
        stop(proc)


class _OnAof:
    """Redis on an AOF file, an API and one `nbar worker` on it (chunks of 5 items): `redis` is
    the server's process (`restart` kills it, waits, and starts it again on the same port and
    file), `base` the API's URL. Everything is stopped at the end of the `with` block."""

    def __init__(self, tmp_path) -> None:
        self.tmp_path, self.port = tmp_path, free_port()
        self.redis, self.url = start_redis(self.port, aof_dir=tmp_path)
        env = {"NBAR_JOBS_URL": self.url, "NBAR_BATCH_CHUNK_ITEMS": "5", "NBAR_JOBS_HEARTBEAT_S": HEARTBEAT_S}
        api_port = free_port()
        self.api = start([nbar(), "serve", "--port", str(api_port), "--workers", "1"], api_port, env=env)
        self.worker = _worker(self.url)
        self.base = f"http://127.0.0.1:{api_port}"

    def __enter__(self) -> _OnAof:
        return self

    def kill_redis(self) -> None:
        self.redis.kill()
        self.redis.wait(10)

    def start_redis(self) -> None:
        self.redis, _ = start_redis(self.port, aof_dir=self.tmp_path)

    def __exit__(self, *exc: object) -> None:
        stop(self.api)
        if self.worker.poll() is None:
            os.killpg(self.worker.pid, signal.SIGTERM)
            self.worker.wait(30)
        self.kill_redis()


def _every_item_once(client: Client, job: str, items: list[dict]) -> None:
    """The batch's lines: every item once, in order, each 200 and equal to the direct answer."""
    lines = [orjson.loads(x) for x in client.result(job, "ndjson").splitlines()]
    assert [x["index"] for x in lines] == list(range(len(items))) and all(x["status"] == 200 for x in lines)
    assert [_comparable(x["answer"]) for x in lines] == _direct(items)


def _until(condition, seconds: float, what: str) -> None:
    deadline = time.monotonic() + seconds
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(0.05)


@needs_redis
def test_redis_gone_for_seconds_mid_batch_loses_nothing(tmp_path, body):
    """Redis killed (SIGKILL) in the middle of a batch and started again 3 s later on the same
    port and AOF file: meanwhile every jobs endpoint answers 503 with Retry-After within 5 s,
    /v1/plan answers 200 and /readyz says the jobs cannot be served; the worker stays up, and
    the batch finishes with every item exactly once, each equal to the direct answer."""
    with _OnAof(tmp_path) as run:
        base, items, client = run.base, _items(), Client(run.base)
        job = client.submit("batch", {"operation": "plan", "items": items})
        _until(lambda: client.status(job)["progress"]["done"] >= 20, 60, "the batch did not start")
        assert client.status(job)["status"] == "running"
        run.kill_redis()
        down_at = time.monotonic()
        calls = {"submit": ("POST", "/v1/jobs", {"operation": "plan", "request": body}),
                 "status": ("GET", f"/v1/jobs/{job}", None), "long poll": ("GET", f"/v1/jobs/{job}?wait=10", None),
                 "result": ("GET", f"/v1/jobs/{job}/result", None), "cancel": ("DELETE", f"/v1/jobs/{job}", None)}
        for name, (method, path, payload) in calls.items():
            began = time.monotonic()
            r = httpx.request(method, base + path, json=payload, timeout=30)
            assert r.status_code == 503 and r.headers.get("retry-after"), (name, r.status_code, r.text[:300])
            assert "Redis cannot be reached" in r.json()["detail"] and time.monotonic() - began < 5, name
        assert httpx.post(base + "/v1/plan", json=body, timeout=30).status_code == 200  # the synchronous API serves on
        ready = httpx.get(base + "/readyz", timeout=10)
        assert ready.status_code == 200 and ready.json()["jobs"]["ready"] is False
        time.sleep(max(0.0, 3.0 - (time.monotonic() - down_at)))
        assert run.worker.poll() is None, "nbar worker exited while Redis was away"
        run.start_redis()
        assert httpx.get(base + "/readyz", timeout=10).json()["jobs"]["ready"] is True
        st = client.status(job)
        assert st["status"] in ("running", "done") and st["progress"]["done"] >= 20  # kept through the restart
        client.wait(job)
        _every_item_once(client, job, items)
        assert run.worker.poll() is None


#: Dramatiq's fetch without its reply: the queue's first message moved into a worker's
#: acknowledgement set (KEYS: the queue, the set), as its script does before it replies.
FETCH_WITHOUT_REPLY = """
local id = redis.call('lpop', KEYS[1])
if id then redis.call('sadd', KEYS[2], id) end
return id
"""


@needs_redis
def test_a_chunk_whose_fetch_lost_its_reply_with_redis_runs_once_redis_is_back(tmp_path):
    """The fetch race of an outage, caused on purpose: Dramatiq's fetch script moved a chunk's
    message into the live worker's acknowledgement set and its reply died with Redis, so no
    thread holds it (made by hand while the worker is paused). With the worker's heartbeat
    going on, nothing requeues it; once Redis has been away and is back, the worker takes a new
    identity and the message goes back to the queue after NBAR_JOBS_HEARTBEAT_S: the batch
    finishes with every item once, each equal to the direct answer."""
    import redis as redis_lib

    from service.jobqueue.connection import NAMESPACE, QUEUE

    with _OnAof(tmp_path) as run:
        client, store = Client(run.base), redis_lib.Redis.from_url(run.url)
        heartbeats = f"{NAMESPACE}:__heartbeats__"
        _until(lambda: store.zcard(heartbeats) == 1, 30, "the worker never fetched")
        (worker_id,) = [raw.decode() for raw in store.zrange(heartbeats, 0, -1)]
        items = _items()[:20]  # four chunks
        os.kill(run.worker.pid, signal.SIGSTOP)
        try:
            job = client.submit("batch", {"operation": "plan", "items": items})
            moved = store.eval(FETCH_WITHOUT_REPLY, 2, f"{NAMESPACE}:{QUEUE}", f"{NAMESPACE}:__acks__.{worker_id}.{QUEUE}")
            assert moved is not None
        finally:
            os.kill(run.worker.pid, signal.SIGCONT)
        _until(lambda: client.status(job)["progress"]["done"] == 15, 60, "the other three chunks did not run")
        time.sleep(float(HEARTBEAT_S) + 1.0)
        st = client.status(job)
        assert st["status"] == "running" and st["progress"]["done"] == 15  # a live worker's set is never requeued
        run.kill_redis()
        time.sleep(1.5)
        assert run.worker.poll() is None
        run.start_redis()
        _until(lambda: client.status(job)["status"] != "running", 60, "the lost chunk never ran")
        _every_item_once(client, job, items)
        assert run.worker.poll() is None

def test_a_workers_broker_tries_a_dropped_call_once_then_takes_a_new_identity():
    """A fetch must not run again on a dropped connection (the messages of the run whose reply
    was lost would be left behind unseen): against a server that accepts and drops every
    connection, `nbar worker`'s broker connects once per call and raises (the API's retries
    once), notes the outage, and takes a new identity once."""
    import socket
    import threading

    from service.jobqueue import connection

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(16)
    accepted: list[int] = []

    def drop_every_connection() -> None:
        while True:
            try:
                conn, _ = server.accept()
            except OSError:
                return
            accepted.append(1)
            conn.close()

    threading.Thread(target=drop_every_connection, daemon=True).start()
    url = f"redis://127.0.0.1:{server.getsockname()[1]}/0"
    try:
        for consumer, connections in ((True, 1), (False, 2)):
            broker = connection.make_broker(url, 2.0, consumer=consumer)
            accepted.clear()
            with pytest.raises(connection.OUTAGE):
                broker.do_qsize(connection.QUEUE)
            assert len(accepted) == connections, consumer
        before = broker.broker_id
        assert broker.renew() and broker.broker_id != before
        assert not broker.renew() and not broker.lost.is_set()  # once per outage
    finally:
        server.close()
