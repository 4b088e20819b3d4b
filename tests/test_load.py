"""Load: admission by expected wait, cheap refusals with Retry-After, no work for clients that left.

The rule and the cost model on their own; the pool with real worker processes (work of departed
clients never runs, or is called off); and a real `nbar serve` under closed-loop load
(`service.loadgen`), each ratio against a baseline measured in the same run."""

from __future__ import annotations

import asyncio
import re
import socket
import threading
import time
from pathlib import Path

import httpx
import orjson
import pytest

from service.admission import PRIOR_S_PER_UNIT, Admission, Cost, CostModel, Refusal
from service.caps import cost_of
from service.http import door
from service.http.door import SHUTTING_DOWN
from service.launch import free_port, nbar, start, stop
from service.loadgen import load
from service.models import PlanRequest, RefineRequest
from service.pool import PREFETCH, ClientGone, WorkerPool
from tests import load_work
from tests.test_faults import SLOW_ENV


def metric(port: int, name: str, labels: str = "") -> float:
    """A sample of the server's /metrics (0 when absent)."""
    text = httpx.get(f"http://127.0.0.1:{port}/metrics", timeout=10).text
    found = re.search(rf"^{re.escape(name)}{re.escape(labels)} (\S+)$", text, flags=re.M)
    return float(found.group(1)) if found else 0.0


# --- the rule ------------------------------------------------------------------------------------

def test_a_request_is_admitted_while_the_work_ahead_lets_it_start_within_the_bound():
    rule = Admission(workers=2, queue=3, max_wait_s=2.0)
    assert rule.refusal(ahead_s=3.9, waiting=0, time_limit_s=120) is None  # 1.95 s of wait
    late = rule.refusal(ahead_s=4.2, waiting=0, time_limit_s=120)
    assert late is not None and late.reason == "wait" and late.retry_after_s == 1
    assert "about 2.1 s, more than the 2 s allowed (NBAR_MAX_WAIT_S)" in late.detail
    far = rule.refusal(ahead_s=20.0, waiting=0, time_limit_s=120)
    assert far is not None and far.retry_after_s == 8  # 10 s of wait drains to 2 s in 8
    short = rule.refusal(ahead_s=3.0, waiting=0, time_limit_s=1.0)  # never past the request's own limit
    assert short is not None and short.reason == "wait" and "the 1 s allowed" in short.detail
    full = rule.refusal(ahead_s=0.0, waiting=3, time_limit_s=120)
    assert full is not None and full.reason == "queue" and "(NBAR_QUEUE)" in full.detail and full.retry_after_s == 1
    assert rule.refusal(ahead_s=1e6, waiting=0, time_limit_s=120).retry_after_s == 60  # type: ignore[union-attr]


def test_the_cost_of_a_kind_is_learnt_from_its_runs():
    costs = CostModel()
    assert costs.estimate(Cost("plan", 6)) == pytest.approx(6 * PRIOR_S_PER_UNIT["plan"])
    assert costs.estimate(Cost("plot:obstacles", 6)) == pytest.approx(6 * PRIOR_S_PER_UNIT["plot"])  # its endpoint's
    costs.observe(Cost("plan", 6), 0.006)
    assert costs.estimate(Cost("plan", 12)) == pytest.approx(0.012)  # the first run replaces the prior
    costs.observe(Cost("plan", 6), 0.012)
    assert costs.estimate(Cost("plan", 6)) == pytest.approx(0.8 * 0.006 + 0.2 * 0.012)
    costs.observe(Cost("plan", 6), float("nan"))  # ignored
    assert costs.estimate(Cost("plan", 6)) == pytest.approx(0.8 * 0.006 + 0.2 * 0.012)


def test_a_request_costs_its_links_its_knots_and_its_kind(body):
    assert cost_of("plan", PlanRequest.model_validate(body)) == Cost("plan", 6)
    assert cost_of("refine", RefineRequest.model_validate({**body, "knots": 50})) == Cost("refine", 300)
    among = PlanRequest.model_validate({**body, "obstacles": [{"point": [5.0, 5.0]}]})
    assert cost_of("plan", among) == Cost("plan:obstacles", 6)
    assert cost_of("plan", b"x" * 6000) == Cost("plan:large", 100)  # a large body by its bytes


def test_refusals_are_held_but_never_more_than_held_max_at_once(monkeypatch):
    monkeypatch.setattr(door, "HELD_MAX", 2)
    busy = Refusal("wait", "busy", 1)

    async def scenario() -> tuple[int, int]:
        holds = [asyncio.ensure_future(door.hold(busy)) for _ in range(5)] + [asyncio.ensure_future(door.hold(SHUTTING_DOWN))]
        await asyncio.sleep(0.1)  # well within the hold
        done = sum(h.done() for h in holds)
        await asyncio.gather(*holds)
        return done, door._held

    assert asyncio.run(scenario()) == (4, 0)  # two held; three past the bound and shutdown's answered at once


# --- the pool, with real workers -------------------------------------------------------------------

def test_queued_and_handed_work_of_departed_clients_never_runs(tmp_path: Path):
    """One worker held by a long job; more jobs than it takes in (some handed to pebble, the rest
    queued here), whose clients all leave: none of them runs."""
    extra = PREFETCH + 4  # PREFETCH - 1 handed over besides the holder, 5 queued

    async def scenario(pool: WorkerPool) -> list[BaseException | None]:
        await pool.warm_up()
        holder = asyncio.ensure_future(pool.run(60, load_work.hold, 1.5))
        await asyncio.sleep(0.3)  # the holder runs
        leave = [asyncio.get_running_loop().create_future() for _ in range(extra)]
        runs = [asyncio.ensure_future(pool.run(60, load_work.mark, str(tmp_path / f"{k}"), gone=leave[k]))
                for k in range(extra)]
        await asyncio.sleep(0.1)
        assert len(pool.waiting) == extra - (PREFETCH - 1) and pool.handed == PREFETCH
        for f in leave:
            f.set_result(None)
        outcomes = await asyncio.gather(*runs, return_exceptions=True)
        assert await holder == 1.5
        assert await pool.run(60, load_work.mark, str(tmp_path / "after")) == str(tmp_path / "after")
        return outcomes

    pool = WorkerPool(workers=1, queue=100, max_wait_s=100)
    try:
        outcomes = asyncio.run(scenario(pool))
    finally:
        pool.shutdown(1)
    assert all(isinstance(o, ClientGone) for o in outcomes), outcomes
    assert sorted(p.name for p in tmp_path.iterdir()) == ["after"]  # only the job after them ran
    assert pool.stats["dropped_queued"] == 5 and pool.stats["dropped_running"] == PREFETCH - 1, pool.stats
    assert pool.in_flight == 0 and pool.ahead_s == 0.0 and pool.free_slots and len(pool.free_slots) == PREFETCH


def test_a_running_job_whose_client_left_is_called_off_at_its_next_check(tmp_path: Path):
    async def scenario(pool: WorkerPool) -> None:
        await pool.warm_up()
        leave = asyncio.get_running_loop().create_future()
        spin = asyncio.ensure_future(pool.run(60, load_work.until_called_off, 30.0, str(tmp_path / "ran"), gone=leave))
        await asyncio.sleep(0.5)
        leave.set_result(None)
        with pytest.raises(ClientGone):
            await spin
        # the worker is free again: the next job runs at once, not after the 30 s
        await asyncio.wait_for(pool.run(60, load_work.hold, 0.0), 10)

    pool = WorkerPool(workers=1, queue=100, max_wait_s=100)
    try:
        asyncio.run(scenario(pool))
    finally:
        pool.shutdown(1)
    ran = float((tmp_path / "ran").read_text())
    assert 0.4 < ran < 5.0, ran
    assert pool.stats["dropped_running"] == 1 and pool.stats["worker_deaths"] == 0, pool.stats


def test_the_pool_refuses_past_the_wait_bound_with_the_seconds_to_retry():
    async def scenario(pool: WorkerPool) -> None:
        await pool.warm_up()
        holders = [asyncio.ensure_future(pool.run(60, load_work.hold, 1.0, cost=Cost("hold", 1))) for _ in range(3)]
        await asyncio.sleep(0.05)
        pool.admission.max_wait_s = 0.5  # admitted under a looser bound; now 3 s of work are ahead
        refused = pool.refusal(60)
        assert refused is not None and refused.reason == "wait" and refused.retry_after_s >= 1
        await asyncio.gather(*holders)
        assert pool.refusal(60) is None and pool.expected_wait() == 0.0

    pool = WorkerPool(workers=1, queue=100, max_wait_s=100)
    pool.costs.observe(Cost("hold", 1), 1.0)  # the holders are known to take a second each
    try:
        asyncio.run(scenario(pool))
    finally:
        pool.shutdown(1)
    assert pool.admitted["hold"] == 3 and sum(pool.waits.counts) == 3


# --- a real server ---------------------------------------------------------------------------------

def test_overload_is_shed_goodput_holds_every_refusal_says_when_and_it_recovers(body):
    """The issue's wrk runs, with the asyncio generator: `nbar serve --workers 2`, default
    settings, the Fig. 1 six-bar plan from 8, 32 and 256 closed-loop connections."""
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port), "--workers", "2"], port)
    try:
        load(port, "/v1/plan", body, 8, 1.0)  # the workers' first plans, and the cost model's
        base = load(port, "/v1/plan", body, 8, 3.0)
        busy = load(port, "/v1/plan", body, 32, 3.0)
        over = load(port, "/v1/plan", body, 256, 3.0)
        began = time.perf_counter()
        after = httpx.post(f"http://127.0.0.1:{port}/v1/plan", json=body, timeout=30)
        recovered = time.perf_counter() - began
        dropped = metric(port, "nbar_dropped_total", '{stage="queued"}') + metric(port, "nbar_dropped_total",
                                                                                '{stage="running"}')
        refused = metric(port, "nbar_refusals_total", '{reason="connections"}')
    finally:
        stop(proc)
    table = {r.connections: (round(r.goodput), round(r.goodput / base.goodput, 2), r.statuses(),
                             round(r.percentile(99), 3)) for r in (base, busy, over)}
    assert base.statuses() == {200: len(base.answers)}, table
    assert busy.statuses() == {200: len(busy.answers)} and busy.goodput >= 0.8 * base.goodput, table
    assert busy.percentile(99) <= 0.5, table
    assert over.goodput >= 0.7 * base.goodput, table
    others = [a for a in over.answers if a.status != 200]
    assert others and all(a.status == 503 and a.retry_after is not None and int(a.retry_after) >= 1 for a in others), table
    assert over.longest() <= 5.0, table
    assert after.status_code == 200 and recovered <= 1.0, (after.status_code, recovered)
    assert refused >= len(others) and dropped > 0, (refused, dropped)  # the connections cut at the end left work


def _answer_of(s: socket.socket) -> bytes:
    """Read one whole answer (head and Content-Length body) from `s`, or until it closes."""
    data = b""
    while b"\r\n\r\n" not in data or len(data.split(b"\r\n\r\n", 1)[1]) < int(
            re.search(rb"content-length: (\d+)", data, flags=re.I).group(1)):  # type: ignore[union-attr]
        chunk = s.recv(65536)
        if not chunk:
            break
        data += chunk
    return data


def _raw_head(port: int, head: bytes, timeout: float) -> tuple[bytes, float]:
    """Send `head` on a new connection and read the answer: the bytes and the seconds it took."""
    began = time.perf_counter()
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as s:
        s.sendall(head)
        data = _answer_of(s)
    return data, time.perf_counter() - began


def test_past_the_wait_bound_a_request_is_refused_before_its_body_is_read(body, slow_body):
    """One worker busy with a refinement of seconds and a wait bound of half a second: a request
    whose body never comes is answered 503 with Retry-After at once (after the hold), not 408
    after the body stall (one announcing a large body has its connection closed too), and the
    next request after the work is done gets its 200."""
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port,
                 env={"NBAR_WORKERS": "1", "NBAR_MAX_WAIT_S": "0.5", **SLOW_ENV})
    slow: dict = {}
    try:
        worker = threading.Thread(target=lambda: slow.update(r=httpx.post(f"http://127.0.0.1:{port}/v1/refine",
                                                                           json=slow_body, timeout=120)))
        worker.start()
        time.sleep(1.0)
        head = (f"POST /v1/plan HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                f"Content-Length: {len(orjson.dumps(body))}\r\n\r\n").encode()
        data, seconds = _raw_head(port, head, timeout=20)
        big = head.replace(f"Content-Length: {len(orjson.dumps(body))}".encode(), b"Content-Length: 50000000")
        big_data, _ = _raw_head(port, big, timeout=20)  # a large body: refused and its connection closed
        worker.join(120)
        refused = metric(port, "nbar_refusals_total", '{reason="wait"}')
        after = httpx.post(f"http://127.0.0.1:{port}/v1/plan", json=body, timeout=30)
    finally:
        stop(proc)
    assert data.startswith(b"HTTP/1.1 503") and re.search(rb"retry-after: [1-9]\d*\r\n", data, flags=re.I), data[:300]
    assert b"NBAR_MAX_WAIT_S" in data and seconds < 5, (data[:300], seconds)
    assert b"connection: close" not in data.lower()  # a small body's connection is kept
    assert big_data.startswith(b"HTTP/1.1 503") and b"connection: close" in big_data.lower(), big_data[:300]
    assert slow["r"].status_code == 200 and after.status_code == 200 and refused >= 1


def test_connections_past_the_limit_get_503_with_retry_after_and_the_others_are_served(body):
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port, env={"NBAR_WORKERS": "1", "NBAR_MAX_CONNECTIONS": "3"})
    data = orjson.dumps(body)
    request = (f"POST /v1/plan HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {len(data)}"
               "\r\n\r\n").encode() + data

    def ask(s: socket.socket) -> bytes:
        s.sendall(request)
        return _answer_of(s)

    try:
        time.sleep(0.3)  # the readiness probe's connection has closed
        kept = [socket.create_connection(("127.0.0.1", port), timeout=30) for _ in range(3)]
        firsts = [ask(s) for s in kept]
        extra = socket.create_connection(("127.0.0.1", port), timeout=30)
        refused = ask(extra)
        closed = extra.recv(1) == b""  # the server closed it
        seconds = [ask(s) for s in kept]  # the three within the limit go on being served
        for s in [*kept, extra]:
            s.close()
        counted = metric(port, "nbar_refusals_total", '{reason="connections"}')
    finally:
        stop(proc)
    assert all(a.startswith(b"HTTP/1.1 200") for a in firsts + seconds)
    assert refused.startswith(b"HTTP/1.1 503") and re.search(rb"retry-after: [1-9]\d*\r\n", refused, flags=re.I)
    assert b"NBAR_MAX_CONNECTIONS" in refused and closed and counted == 1, refused[:300]


def test_a_refinement_whose_client_left_is_called_off_and_frees_its_worker(body, slow_body):
    """The refiner's deadline checks stop a refinement of seconds once its client has gone; the
    one worker then answers a plan at once."""
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port, env={"NBAR_WORKERS": "1", **SLOW_ENV})
    try:
        began = time.perf_counter()
        assert httpx.post(f"http://127.0.0.1:{port}/v1/refine", json=slow_body, timeout=120).status_code == 200
        alone = time.perf_counter() - began  # the refinement to its end, on this machine now
        data = orjson.dumps(slow_body)
        head = (f"POST /v1/refine HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                f"Content-Length: {len(data)}\r\n\r\n").encode()
        with socket.create_connection(("127.0.0.1", port), timeout=30) as s:
            s.sendall(head + data)
            time.sleep(1.0)  # it runs; then the client leaves
        began = time.perf_counter()
        after = httpx.post(f"http://127.0.0.1:{port}/v1/plan", json=body, timeout=60)
        waited = time.perf_counter() - began
        called_off = metric(port, "nbar_dropped_total", '{stage="running"}')
        deaths = metric(port, "nbar_pool_worker_deaths_total")
    finally:
        stop(proc)
    # answered well within the refinement's remaining time (about 1 s against 3-7 s alone), no worker killed
    assert after.status_code == 200 and called_off == 1 and deaths == 0, (after.status_code, called_off, deaths)
    assert waited < 0.8 * (alone - 1.0), (waited, alone)


def test_the_load_generator_counts_what_the_server_answers(body):
    """The generator's own check: against a server at rest, 2 connections for a second answer only
    200s, as many as the server's request counter says."""
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port, env={"NBAR_WORKERS": "1"})
    try:
        run = load(port, "/v1/plan", body, 2, 1.0)
        time.sleep(0.3)
        counted = metric(port, "nbar_requests_total", '{method="POST",route="/v1/plan",status="200"}')
    finally:
        stop(proc)
    got = run.statuses().get(200, 0)
    assert run.statuses() == {200: got} and got > 0
    assert got <= counted <= got + 2, (got, counted)  # the requests cut at the end may still be answered
