"""Faults caused for real against `nbar serve` on loopback: workers killed mid-request, SIGTERM
with work in flight, requests past the work caps, huge and malformed bodies, odd inputs. After
each, the answers are checked and so is what is left running."""

from __future__ import annotations

import os
import signal
import threading
import time

import httpx
import numpy as np
import pytest

from planner.random import random_problem
from service.launch import free_port, in_group, nbar, start, stop, workers
from tests.truth import check_path

#: The cap on knots x links that admits `slow_body`.
SLOW_ENV = {"NBAR_MAX_REFINE_CELLS": "1000000"}


def _in_background(fn) -> tuple[threading.Thread, dict]:
    box: dict = {}

    def run() -> None:
        try:
            box["response"] = fn()
        except Exception as exc:  # noqa: BLE001 - reported by the test
            box["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread, box


def test_killed_workers_cost_one_request_and_are_replaced(slow_body, body):
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port, env={"NBAR_WORKERS": "2", **SLOW_ENV})
    url = f"http://127.0.0.1:{port}"
    try:
        thread, box = _in_background(lambda: httpx.post(f"{url}/v1/refine", json=slow_body, timeout=60))
        time.sleep(1.5)  # the refinement is running
        killed = workers(proc.pid)
        assert len(killed) == 2, killed
        killed_at = time.monotonic()
        for pid in killed:
            os.kill(pid, signal.SIGKILL)
        thread.join(30)
        answer = box["response"]
        assert answer.status_code == 503 and answer.headers["retry-after"] == "2", answer.text[:300]
        assert "the worker running this request died" in answer.json()["detail"]
        assert time.monotonic() - killed_at < 5  # answered promptly, not at the time limit
        ok = 0
        deadline = time.monotonic() + 15
        while ok < 10 and time.monotonic() < deadline:
            r = httpx.post(f"{url}/v1/plan", json=body, timeout=15)
            if r.status_code == 200:
                check_path(body["lengths"], body["start"], body["goal"], np.array(r.json()["path"]), 0.05)
                ok += 1
            else:
                assert r.status_code == 503 and "retry-after" in r.headers, r.text[:300]
                time.sleep(0.2)
        assert ok == 10, f"{ok} of 10 requests succeeded within 15 s of the kill"
        assert httpx.get(f"{url}/readyz", timeout=5).status_code == 200
        assert set(workers(proc.pid)).isdisjoint(killed) and len(workers(proc.pid)) == 2
        metrics = httpx.get(f"{url}/metrics", timeout=5).text
        assert "nbar_pool_worker_deaths_total 1.0" in metrics and "nbar_pool_workers_alive 2.0" in metrics
    finally:
        stop(proc)


def test_a_request_past_its_time_limit_frees_its_worker_at_once(slow_body, body):
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port, env={"NBAR_WORKERS": "1", "NBAR_REQUEST_TIMEOUT_S": "1", **SLOW_ENV})
    url = f"http://127.0.0.1:{port}"
    try:
        before = workers(proc.pid)
        r = httpx.post(f"{url}/v1/refine", json=slow_body, timeout=60)
        assert r.status_code == 504 and "its work was stopped" in r.json()["detail"]
        began = time.monotonic()
        r = httpx.post(f"{url}/v1/plan", json=body, timeout=30)  # the one worker is free again
        assert r.status_code == 200 and time.monotonic() - began < 10
        assert set(workers(proc.pid)).isdisjoint(before)  # the worker was killed and replaced
    finally:
        stop(proc)


def test_sigterm_lets_work_finish_then_leaves_no_process(slow_body):
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port, env={"NBAR_WORKERS": "2", **SLOW_ENV})
    url = f"http://127.0.0.1:{port}"
    small = {**slow_body, "knots": 100}  # about a second
    thread, box = _in_background(lambda: httpx.post(f"{url}/v1/refine", json=small, timeout=60))
    time.sleep(0.5)
    assert len(workers(proc.pid)) == 2
    os.kill(proc.pid, signal.SIGTERM)
    proc.wait(60)
    thread.join(30)
    assert box["response"].status_code == 200 and box["response"].json()["status"] in ("optimal", "acceptable")
    time.sleep(0.5)
    assert in_group(proc.pid) == []  # no worker, no resource tracker left behind


def test_sigterm_past_the_grace_period_answers_503_and_stops_the_work(slow_body):
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port, env={"NBAR_WORKERS": "1", "NBAR_SHUTDOWN_GRACE_S": "1", **SLOW_ENV})
    url = f"http://127.0.0.1:{port}"
    long = {**slow_body, "time_limit_s": 60}
    thread, box = _in_background(lambda: httpx.post(f"{url}/v1/refine", json=long, timeout=60))
    time.sleep(1.0)
    began = time.monotonic()
    os.kill(proc.pid, signal.SIGTERM)
    thread.join(30)
    proc.wait(30)
    answer = box["response"]
    assert answer.status_code == 503 and "shutting down" in answer.json()["detail"]
    assert time.monotonic() - began < 10
    time.sleep(0.5)
    assert in_group(proc.pid) == []


@pytest.fixture(scope="module")
def server():
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port,
                 env={"NBAR_WORKERS": "1", "NBAR_MAX_PLAN_CELLS": "200000", "NBAR_MAX_REFINE_CELLS": "20000"})
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        stop(proc)


def test_work_caps_are_413_before_the_work(server, body):
    p = random_problem(1000, "connected", np.random.default_rng(3))
    big = {"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist(), "max_step": 1e-3}
    began = time.monotonic()
    r = httpx.post(f"{server}/v1/plan", json=big, timeout=60)
    out = r.json()
    assert r.status_code == 413 and out["limit"] == 200 and out["estimate"] > 200, str(out)[:300]
    assert "the path needs more than 200 samples at max_step = 0.001 rad" in out["detail"]
    assert time.monotonic() - began < 5  # stopped at the cap, not after sampling it all
    r = httpx.post(f"{server}/v1/refine", json={**big, "max_step": 0.05, "knots": 30}, timeout=30)
    assert r.status_code == 413 and "`knots` x links = 30 x 1000 = 30000, more than the 20000 allowed" in r.json()["detail"]


def test_error_answers_are_bounded_and_do_not_stall_the_service(server):
    bad = {"lengths": ["x"] * 200_000, "start": [0.0] * 3, "goal": [0.0] * 3, "y" * 10_000_000: 1}
    thread, box = _in_background(lambda: httpx.post(f"{server}/v1/plan", json=bad, timeout=60))
    stalls = []  # (seconds, whether the bad request was still in flight)
    while thread.is_alive() or len(stalls) < 3:
        began, in_flight = time.monotonic(), thread.is_alive()
        assert httpx.get(f"{server}/healthz", timeout=10).status_code == 200
        stalls.append((time.monotonic() - began, in_flight))
        time.sleep(0.05)
    r = box["response"]
    assert r.status_code == 422 and len(r.content) < 10_000, len(r.content)
    detail = r.json()["detail"]
    assert len(detail) == 21 and detail[-1]["msg"].startswith("... and ") and detail[-1]["type"] == "too_many_errors"
    assert all(len(str(x)) < 100 for d in detail for x in d["loc"])
    assert sum(in_flight for _, in_flight in stalls) >= 2, stalls  # measured while the bad body was handled
    assert max(seconds for seconds, _ in stalls) < 0.5, stalls


def test_bodies_over_the_limit_are_413_chunked_too():
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port, env={"NBAR_WORKERS": "1", "NBAR_MAX_BODY_BYTES": "100000"})
    try:
        def chunks():
            yield b'{"lengths": ['
            for _ in range(50):
                yield b"1.0, " * 1000
            yield b"1.0]}"

        r = httpx.post(f"http://127.0.0.1:{port}/v1/topology", content=chunks(), timeout=30,
                       headers={"content-type": "application/json"})
        assert r.status_code == 413 and "larger than 100000 bytes" in r.json()["detail"]
    finally:
        stop(proc)


def test_the_api_key_is_checked_before_the_body_is_read():
    import socket

    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port, env={"NBAR_WORKERS": "1", "NBAR_API_KEY": "sesame"})
    try:
        # announce 100 MB, send 1 kB, and read: only an answer given before the body is read can come
        with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
            sock.sendall(b"POST /v1/plan HTTP/1.1\r\nHost: localhost\r\nContent-Type: application/json\r\n"
                         b"Content-Length: 100000000\r\n\r\n" + b" " * 1000)
            head = sock.recv(4096)
        assert head.startswith(b"HTTP/1.1 401") and b"www-authenticate: bearer" in head.lower(), head[:300]
    finally:
        stop(proc)


@pytest.mark.parametrize("scale", [1e-300, 1e300])
def test_any_positive_scale_of_lengths_plans_and_refines(server, body, scale):
    scaled = {**body, "lengths": [x * scale for x in body["lengths"]]}
    r = httpx.post(f"{server}/v1/plan", json=scaled, timeout=30)
    assert r.status_code == 200 and r.json()["exists"]
    check_path(body["lengths"], body["start"], body["goal"], np.array(r.json()["path"]), 0.05)
    r = httpx.post(f"{server}/v1/refine", json={**scaled, "knots": 30}, timeout=30)
    assert r.status_code == 200 and r.json()["status"] in ("optimal", "acceptable")
    check_path(body["lengths"], body["start"], body["goal"], np.array(r.json()["path"]), 0.05)


@pytest.mark.parametrize("given, kept", [("abc-123", True), ("ü" * 3, False), ("x" * 500, False), ("a b", False)])
def test_request_ids_are_sanitised(server, given, kept):
    r = httpx.get(f"{server}/healthz", headers=[(b"x-request-id", given.encode())], timeout=5)
    assert r.status_code == 200
    rid = r.headers["x-request-id"]
    assert (rid == given) is kept and len(rid) <= 128 and rid.isascii()


def test_a_client_that_never_finishes_its_headers_is_disconnected():
    import socket

    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port, env={"NBAR_WORKERS": "1", "NBAR_HEADER_TIMEOUT_S": "1"})
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
            sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: local")  # and nothing more
            began = time.monotonic()
            assert sock.recv(1024) == b""  # the server closed the connection
            assert 0.5 < time.monotonic() - began < 5
        assert httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=5).status_code == 200  # others are served
    finally:
        stop(proc)
