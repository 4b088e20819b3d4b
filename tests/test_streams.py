"""Streams finish: a client that reads slower than the request-body stall timer
(`NBAR_BODY_STALL_S`, 1 s here) still gets a batch's ndjson and a spooled npy answer whole, and
a request body that stalls is still answered 408.

The client is a raw socket with a small receive buffer that reads a fixed number of bytes per
tick, so the answer takes several times the timer to arrive; it decodes the chunked body itself
and checks its end (the zero-length chunk), or the Content-Length."""

from __future__ import annotations

import io
import socket
import time

import httpx
import numpy as np
import orjson
import pytest

from planner.random import random_problem
from service.launch import free_port, nbar, start, stop

STALL_S = 1.0


@pytest.fixture(scope="module")
def server():
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port), "--workers", "2"], port,
                 env={"NBAR_BODY_STALL_S": str(STALL_S), "NBAR_BATCH_CHUNK_ITEMS": "10"})
    try:
        yield port
    finally:
        stop(proc)


def slow_get(port: int, path: str, rate: float, piece: int = 8192) -> tuple[int, dict, bytes, float]:
    """GET `path` read at about `rate` bytes/s: (status, headers, the decoded body, seconds). The
    body is whole or this raises: a chunked body must end with its zero-length chunk, a sized
    one must have all its bytes."""
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 16384)
    sock.settimeout(30)
    sock.connect(("127.0.0.1", port))
    sock.sendall(f"GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n".encode())
    began = time.monotonic()
    raw = bytearray()
    while True:
        data = sock.recv(piece)
        if not data:
            break
        raw += data
        time.sleep(len(data) / rate)
    seconds = time.monotonic() - began
    sock.close()
    head, _, rest = bytes(raw).partition(b"\r\n\r\n")
    lines = head.decode().split("\r\n")
    status = int(lines[0].split()[1])
    headers = {k.lower(): v.strip() for k, v in (x.split(":", 1) for x in lines[1:])}
    if headers.get("transfer-encoding") == "chunked":
        body, buf = bytearray(), io.BytesIO(rest)
        while True:
            size_line = buf.readline()
            if not size_line.endswith(b"\r\n"):
                raise AssertionError(f"the chunked body was cut after {len(body)} bytes ({seconds:.1f} s)")
            size = int(size_line.split(b";")[0], 16)
            if size == 0:
                break
            chunk = buf.read(size + 2)
            if len(chunk) < size + 2:
                raise AssertionError(f"the chunked body was cut after {len(body) + len(chunk)} bytes ({seconds:.1f} s)")
            body += chunk[:size]
        return status, headers, bytes(body), seconds
    expected = int(headers["content-length"])
    assert len(rest) == expected, f"{len(rest)} of {expected} bytes arrived ({seconds:.1f} s)"
    return status, headers, rest, seconds


def test_a_slow_reader_gets_a_batchs_ndjson_whole(server, body):
    items = [{**body, "max_step": 0.004 + 0.0001 * k} for k in range(40)]
    with httpx.Client(base_url=f"http://127.0.0.1:{server}", timeout=120) as c:
        job = c.post("/v1/jobs", json={"operation": "batch", "request": {"operation": "plan", "items": items}}).json()
        assert c.get(job["url"], params={"wait": 60}).json()["status"] == "done"
        size = len(c.get(job["url"] + "/result", params={"format": "ndjson"}).content)
    rate = size / (4 * STALL_S)  # the answer takes about 4 stall timers to read
    status, headers, data, seconds = slow_get(server, job["url"] + "/result?format=ndjson", rate)
    assert status == 200 and seconds > 3 * STALL_S, (status, seconds)
    lines = [orjson.loads(x) for x in data.splitlines()]
    assert [x["index"] for x in lines] == list(range(40)) and {x["status"] for x in lines} == {200}


def test_a_slow_reader_gets_a_spooled_npy_answer_whole(server):
    p = random_problem(1000, "connected", np.random.default_rng(5))
    req = {"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist(), "max_step": 0.002}
    with httpx.Client(base_url=f"http://127.0.0.1:{server}", timeout=120) as c:
        job = c.post("/v1/jobs", json={"operation": "plan", "request": req}).json()
        assert c.get(job["url"], params={"wait": 60}).json()["status"] == "done"
        fast = c.get(job["url"] + "/result", params={"format": "npy"}).content
    assert len(fast) > 8 << 20  # large enough to be spooled
    # and the same answer straight from /v1/plan, spooled through /dev/shm, read slowly
    import http.client

    conn = http.client.HTTPConnection("127.0.0.1", server, timeout=120)
    conn.request("POST", "/v1/plan?format=npy", orjson.dumps(req), {"Content-Type": "application/json"})
    res = conn.getresponse()
    assert res.status == 200
    rate = len(fast) / (4 * STALL_S)
    read, began = bytearray(), time.monotonic()
    while piece := res.read(65536):
        read += piece
        time.sleep(len(piece) / rate)
    conn.close()
    assert time.monotonic() - began > 3 * STALL_S and len(read) == len(fast)
    assert np.array_equal(np.load(io.BytesIO(bytes(read))), np.load(io.BytesIO(fast)))
    status, _, data, seconds = slow_get(server, job["url"] + "/result?format=npy", rate)
    assert status == 200 and seconds > 3 * STALL_S and data == fast


def test_a_request_body_that_stalls_is_still_answered_408(server):
    sock = socket.create_connection(("127.0.0.1", server), timeout=10)
    sock.sendall(b"POST /v1/plan HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{\"len")
    began = time.monotonic()
    answer = b""
    while piece := sock.recv(65536):
        answer += piece
    sock.close()
    assert answer.startswith(b"HTTP/1.1 408") and b"stalled for 1 s" in answer, answer[:200]
    assert time.monotonic() - began < 5 * STALL_S
