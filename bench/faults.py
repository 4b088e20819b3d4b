"""Faults and memory: what an operator sees when things go wrong, measured on `nbar serve` on
loopback (2 workers).

- Recovery after a worker kill: both workers are killed with SIGKILL in the middle of a
  refinement; the table gives how long until that request's answer, until /readyz is 200
  again, and until a six-bar plan succeeds.
- Shutdown with work in flight: SIGTERM while a refinement of about a second runs; the time
  until the server exits, the status that request got, and the processes of its group left.
- Peak memory per request: each request runs as the worker runs it (`service.endpoints.answers.request_job`,
  serialisation included) in a fresh process; the table gives its peak RSS above the process's
  RSS after the imports, and the answer's size.
Run: `python -m bench.faults` (`--quick`: smaller memory cases, as CI runs it).
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import resource
import signal
import threading
import time

import httpx
import numpy as np

from bench._cli import exit_on_sigterm
from bench._table import header, row
from planner.examples import fig1_six_bars
from planner.random import random_problem
from service.launch import free_port, in_group, nbar, start, stop, workers

#: The cap on knots x links that admits the slow refinement (1000 links, 600 knots: about 7 s).
SLOW_ENV = {"NBAR_MAX_REFINE_CELLS": "1000000"}


def _problem(n: int, seed: int = 11) -> dict:
    p = random_problem(n, "connected", np.random.default_rng(seed))
    return {"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist()}


def _background(fn) -> tuple[threading.Thread, dict]:
    box: dict = {}
    thread = threading.Thread(target=lambda: box.setdefault("answer", fn()), daemon=True)
    thread.start()
    return thread, box


def recovery() -> dict:
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port, env={"NBAR_WORKERS": "2", **SLOW_ENV})
    url = f"http://127.0.0.1:{port}"
    six = fig1_six_bars()["connected"]
    plan = {"lengths": six.lengths.tolist(), "start": six.start.tolist(), "goal": six.goal.tolist()}
    try:
        slow = {**_problem(1000), "knots": 600, "solver": "structured"}
        thread, box = _background(lambda: httpx.post(f"{url}/v1/refine", json=slow, timeout=120))
        time.sleep(1.5)
        killed = time.monotonic()
        for pid in workers(proc.pid):
            os.kill(pid, signal.SIGKILL)
        thread.join(60)
        answered = time.monotonic() - killed
        while httpx.get(f"{url}/readyz", timeout=10).status_code != 200:
            time.sleep(0.05)
        ready = time.monotonic() - killed
        while httpx.post(f"{url}/v1/plan", json=plan, timeout=30).status_code != 200:
            time.sleep(0.05)
        served = time.monotonic() - killed
        return {"status": box["answer"].status_code, "answered": answered, "ready": ready, "served": served}
    finally:
        stop(proc)


def shutdown() -> dict:
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port, env={"NBAR_WORKERS": "2", **SLOW_ENV})
    url = f"http://127.0.0.1:{port}"
    body = {**_problem(1000), "knots": 100, "solver": "structured"}
    thread, box = _background(lambda: httpx.post(f"{url}/v1/refine", json=body, timeout=120))
    time.sleep(0.5)
    began = time.monotonic()
    os.kill(proc.pid, signal.SIGTERM)
    proc.wait(120)
    exited = time.monotonic() - began
    thread.join(60)
    time.sleep(0.5)
    return {"exited": exited, "status": box["answer"].status_code, "left": len(in_group(proc.pid))}


def _measure(kind: str, body: bytes, fmt: str, out) -> None:
    from service.caps import Caps
    from service.endpoints import answers
    from service.settings import Settings

    caps = Caps.of(Settings())
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    began = time.perf_counter()
    answer = answers.request_job(kind, body, fmt, caps)
    seconds = time.perf_counter() - began
    out.send((resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base, len(answer.body), seconds))


def memory(cases: list[tuple[str, int, dict, str]]) -> list[dict]:
    import orjson

    rows = []
    ctx = multiprocessing.get_context("spawn")
    for kind, n, extra, fmt in cases:
        body = orjson.dumps({**_problem(n), **extra})
        recv, send = ctx.Pipe(duplex=False)
        p = ctx.Process(target=_measure, args=(kind, body, fmt, send))
        p.start()
        peak_kb, size, seconds = recv.recv()
        p.join()
        options = " ".join(f"{k}={v}" for k, v in extra.items())
        rows.append({"request": " ".join(x for x in (kind, f"{n} links", options, f"?format={fmt}") if x),
                     "peak_mb": peak_kb / 1024, "size_mb": size / 2**20, "seconds": seconds})
    return rows


CASES = [("plan", 100, {}, "json"), ("plan", 1000, {}, "json"), ("plan", 10_000, {}, "json"), ("plan", 10_000, {}, "npy"),
         ("refine", 100, {"knots": 100}, "json"), ("refine", 1000, {"knots": 200}, "json")]
QUICK = [("plan", 100, {}, "json"), ("refine", 100, {"knots": 50}, "json")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="small memory cases (CI)")
    args = parser.parse_args()
    exit_on_sigterm()
    r = recovery()
    print(header("after SIGKILL of both workers mid-refine", "seconds"))
    print(row(f"the killed request answered ({r['status']})", f"{r['answered']:.2f}"))
    print(row("/readyz 200 again", f"{r['ready']:.2f}"))
    print(row("a six-bar plan served", f"{r['served']:.2f}"))
    s = shutdown()
    print()
    print(header("SIGTERM with a refinement in flight", "value"))
    print(row("seconds until the server exited", f"{s['exited']:.2f}"))
    print(row("status of the request in flight", s["status"]))
    print(row("processes of its group left", s["left"]))
    print()
    print(header("request (default caps and options)", "peak RSS above imports, MB", "answer MB", "seconds"))
    for m in memory(QUICK if args.quick else CASES):
        print(row(m["request"], f"{m['peak_mb']:.0f}", f"{m['size_mb']:.1f}", f"{m['seconds']:.2f}"))


if __name__ == "__main__":
    main()
