"""Load benchmark: `nbar serve` on a loopback port, bounded concurrent clients for a fixed time
per scenario (it stops by itself): requests per second and p50/p99 latency for six-bar plans,
100-link plans and six-bar refinements; then a 10,000-link plan over HTTP as JSON and as .npy,
from request to parsed array (httpx, and for npy also the standard library's http.client),
against the plan alone in process.
Run: `python -m bench.load` (`--quick` for a short run).
"""

from __future__ import annotations

import argparse
import asyncio
import http.client
import io
import os
import statistics
import time

import httpx
import numpy as np
import orjson

import planner
from bench._cli import exit_on_sigterm
from bench._table import header, row
from planner.examples import fig1_six_bars
from planner.random import random_problem
from service.launch import free_port, nbar, start, stop


def _body(problem, **extra) -> dict:
    return {"lengths": problem.lengths.tolist(), "start": problem.start.tolist(), "goal": problem.goal.tolist(), **extra}


async def _scenario(url: str, route: str, body: dict, clients: int, seconds: float) -> dict:
    latencies, codes = [], []
    deadline = time.perf_counter() + seconds

    async def client(c: httpx.AsyncClient) -> None:
        while time.perf_counter() < deadline:
            began = time.perf_counter()
            r = await c.post(route, json=body)
            latencies.append(time.perf_counter() - began)
            codes.append(r.status_code)

    began = time.perf_counter()
    async with httpx.AsyncClient(base_url=url, timeout=60) as c:
        await asyncio.gather(*(client(c) for _ in range(clients)))
    elapsed = time.perf_counter() - began
    lat = np.array(latencies) * 1e3
    return {"requests": len(codes), "rps": len(codes) / elapsed, "p50": float(np.percentile(lat, 50)),
            "p99": float(np.percentile(lat, 99)), "non_200": sum(c != 200 for c in codes)}


def _post(client: str, port: int, fmt: str, body: dict) -> bytes:
    """POST /v1/plan?format=fmt with httpx or the standard library's http.client (httpx parses
    a large body in Python: about 0.5 s for 165 MB, against 0.1 s); the body's bytes."""
    if client == "httpx":
        r = httpx.post(f"http://127.0.0.1:{port}/v1/plan", params={"format": fmt}, json=body, timeout=300)
        status, content = r.status_code, r.content
    else:
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=300)
        conn.request("POST", f"/v1/plan?format={fmt}", body=orjson.dumps(body), headers={"content-type": "application/json"})
        resp = conn.getresponse()
        status, content = resp.status, resp.read()
        conn.close()
    if status != 200:
        raise SystemExit(f"{fmt} ({client}): {status} {content[:200]!r}")
    return content


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="1 s per scenario, 2,000 links for the big plan")
    parser.add_argument("--clients", type=int, default=8)
    args = parser.parse_args()
    exit_on_sigterm()
    seconds = 1.0 if args.quick else 5.0
    big_n = 2000 if args.quick else 10_000
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port,
                  env={"NBAR_WORKERS": os.environ.get("NBAR_WORKERS", "2"), "NBAR_QUEUE": "64", "NBAR_LOG_LEVEL": "WARNING"})
    url = f"http://127.0.0.1:{port}"
    six = fig1_six_bars()["connected"]
    hundred = random_problem(100, "connected", np.random.default_rng(100))
    scenarios = [("six-bar plan", "/v1/plan", _body(six), 1),
                 ("six-bar plan", "/v1/plan", _body(six), args.clients),
                 ("100-link plan", "/v1/plan", _body(hundred), args.clients),
                 ("six-bar refine", "/v1/refine", _body(six, knots=64), args.clients)]
    try:
        print(header("scenario", "clients", "requests", "requests/s", "p50 ms", "p99 ms", "non-200"))
        for name, route, body, clients in scenarios:
            r = asyncio.run(_scenario(url, route, body, clients, seconds))
            print(row(name, clients, r["requests"], f"{r['rps']:.0f}", f"{r['p50']:.2f}", f"{r['p99']:.2f}", r["non_200"]))
        big = random_problem(big_n, "connected", np.random.default_rng(big_n))
        alone = []
        for _ in range(3):
            began = time.perf_counter()
            planner.plan(big.lengths, big.start, big.goal)
            alone.append(time.perf_counter() - began)
        alone = statistics.median(alone)
        print(f"\n{big_n}-link plan over HTTP, request to parsed array (plan alone, in process, median of 3: {alone:.2f} s)\n")
        print(header("format", "client", "size MB", "median s", "/ plan alone"))
        for fmt, client in (("json", "httpx"), ("npy", "httpx"), ("npy", "http.client")):
            times = []
            for _ in range(3):
                began = time.perf_counter()
                content = _post(client, port, fmt, _body(big))
                if fmt == "json":
                    np.asarray(orjson.loads(content)["path"])
                else:
                    np.load(io.BytesIO(content), allow_pickle=False)
                times.append(time.perf_counter() - began)
            med = statistics.median(times)
            print(row(fmt, client, f"{len(content) / 1e6:.0f}", f"{med:.2f}", f"{med / alone:.2f}"))
    finally:
        stop(proc)


if __name__ == "__main__":
    main()
