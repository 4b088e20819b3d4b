"""Load benchmark: `nbar serve` on a loopback port under closed-loop clients (`service.loadgen`, as
wrk runs them), each scenario for a fixed time.

1. Throughput: requests per second and p50/p99 latency for six-bar plans, 100-link plans and
   six-bar refinements.
2. Overload, `--workers 2` and default settings: the Fig. 1 six-bar plan, then a six-bar
   refinement of 200 knots (a tenth of a second or more of a worker each), from 8, 32 and 256
   connections: goodput (answers 200 per second) against the 8-connection run, the other
   answers (each a 503 with Retry-After, or not), p99 and the longest answer; then one plan
   right after, and what /metrics counted (refusals by reason, work dropped for departed
   clients). With `--wrk` and Debian's wrk on the PATH, the plan's rows are measured by wrk too.
3. A 10,000-link plan over HTTP as JSON and as .npy, from request to parsed array (httpx, and
   for npy also the standard library's http.client), against the plan alone in process.

Run: `python -m bench.load` (`--quick` for a short run).
"""

from __future__ import annotations

import argparse
import http.client
import io
import os
import re
import shutil
import statistics
import subprocess
import tempfile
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
from service.loadgen import Run, load

#: The overload runs' connection counts (the issue's wrk runs).
OVERLOAD_CONNECTIONS = (8, 32, 256)


def _body(problem, **extra) -> dict:
    return {"lengths": problem.lengths.tolist(), "start": problem.start.tolist(), "goal": problem.goal.tolist(), **extra}


def _metrics(port: int) -> dict[str, float]:
    """Refusals by reason and dropped work by stage, from /metrics."""
    text = httpx.get(f"http://127.0.0.1:{port}/metrics", timeout=10).text
    found = re.findall(r'^nbar_(refusals|dropped)_total\{(?:reason|stage)="(\w+)"\} (\S+)$', text, flags=re.M)
    return {f"{kind} {label}": float(value) for kind, label, value in found}


def _wrk(port: int, path: str, body: dict, connections: int, seconds: float) -> tuple[float, int, float]:
    """wrk's run: answers 200 per second, other answers, p99 seconds."""
    script = ('wrk.method = "POST"\nwrk.body = [[' + orjson.dumps(body).decode() + ']]\n'
              'wrk.headers["Content-Type"] = "application/json"\n'
              'done = function(s, latency, r)\n  io.write(string.format("STATS %d %d %d %d\\n", s.requests, '
              's.errors.status, latency:percentile(99), s.duration))\nend\n')
    with tempfile.NamedTemporaryFile("w", suffix=".lua") as f:
        f.write(script)
        f.flush()
        out = subprocess.run(["wrk", "-t2", f"-c{connections}", f"-d{seconds:g}s", "-s", f.name,
                              f"http://127.0.0.1:{port}{path}"], capture_output=True, text=True, check=True).stdout
    requests, other, p99_us, duration_us = (int(x) for x in out.split("STATS ")[1].split()[:4])
    return (requests - other) / (duration_us / 1e6), other, p99_us / 1e6


def _overload_rows(name: str, runs: list[Run]) -> None:
    base = runs[0].goodput
    for r in runs:
        others = [a for a in r.answers if a.status != 200]
        told = sum(a.status == 503 and a.retry_after is not None for a in others)
        print(row(name, r.connections, f"{r.goodput:.0f}", f"{r.goodput / base:.2f}", len(others), told,
                  f"{r.percentile(99) * 1e3:.0f}", f"{r.longest():.2f}"))


def overload(seconds: float, use_wrk: bool) -> None:
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port), "--workers", "2"], port)
    six = fig1_six_bars()["connected"]
    try:
        load(port, "/v1/plan", _body(six), 8, 1.0)  # the workers' first plans
        print(f"\nOverload: `nbar serve --workers 2`, default settings, {seconds:g} s per run\n")
        print(header("request", "connections", "200/s", "against 8", "other answers", "503 + Retry-After",
                     "p99 ms (200s)", "longest s"))
        after = []
        for name, path, body in (("six-bar plan", "/v1/plan", _body(six)),
                                 ("six-bar refine, 200 knots", "/v1/refine", _body(six, knots=200))):
            _overload_rows(name, [load(port, path, body, c, seconds) for c in OVERLOAD_CONNECTIONS])
            began = time.perf_counter()
            status = httpx.post(f"http://127.0.0.1:{port}/v1/plan", json=_body(six), timeout=30).status_code
            after.append(f"after the {name} runs, {status} in {(time.perf_counter() - began) * 1e3:.0f} ms")
        print("\nA plan right after: " + "; ".join(after))
        if use_wrk:
            print("\nThe plan's runs by wrk (-t2)\n")
            print(header("connections", "200/s", "against 8", "other answers", "p99 ms"))
            rates = [(c, *_wrk(port, "/v1/plan", _body(six), c, seconds)) for c in OVERLOAD_CONNECTIONS]
            for c, rate, other, p99 in rates:
                print(row(c, f"{rate:.0f}", f"{rate / rates[0][1]:.2f}", other, f"{p99 * 1e3:.0f}"))
        print("\n/metrics over the whole run: " + ", ".join(f"{k} {v:.0f}" for k, v in sorted(_metrics(port).items())))
    finally:
        stop(proc)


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
    parser.add_argument("--wrk", action="store_true", help="the overload's plan runs by wrk too (Debian's wrk)")
    args = parser.parse_args()
    exit_on_sigterm()
    if args.wrk and shutil.which("wrk") is None:
        raise SystemExit("--wrk: no wrk on the PATH (apt-get install wrk)")
    seconds = 1.0 if args.quick else 5.0
    big_n = 2000 if args.quick else 10_000
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port,
                 env={"NBAR_WORKERS": os.environ.get("NBAR_WORKERS", "2"), "NBAR_LOG_LEVEL": "WARNING"})
    six = fig1_six_bars()["connected"]
    hundred = random_problem(100, "connected", np.random.default_rng(100))
    scenarios = [("six-bar plan", "/v1/plan", _body(six), 1),
                 ("six-bar plan", "/v1/plan", _body(six), args.clients),
                 ("100-link plan", "/v1/plan", _body(hundred), args.clients),
                 ("six-bar refine", "/v1/refine", _body(six, knots=64), args.clients)]
    try:
        print(header("scenario", "clients", "requests", "requests/s", "p50 ms", "p99 ms", "non-200"))
        for name, route, body, clients in scenarios:
            r = load(port, route, body, clients, seconds)
            print(row(name, clients, len(r.answers), f"{len(r.answers) / r.seconds:.0f}", f"{r.percentile(50, None) * 1e3:.2f}",
                      f"{r.percentile(99, None) * 1e3:.2f}", sum(a.status != 200 for a in r.answers)))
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
    overload(seconds, args.wrk)


if __name__ == "__main__":
    main()
