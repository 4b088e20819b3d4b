"""Jobs benchmark: a batch of six-bar plans (the paper's Fig. 1 connected six-bar with goals
spread over its C-space) through the embedded default (`nbar serve --workers 2`) and through
Redis with 1 and 2 `nbar worker`s (one thread each), side by side in one run; items per second
from submission until the job is done (polled every 0.2 s), each against 1 Redis worker, and
then the fetch of all its lines (ndjson, parsed) on its own. Then the overhead
of one job against the direct call: a six-bar plan as a job (submit, poll every 50 ms, fetch)
against `POST /v1/plan` on the same server, medians of 20.
Run: `python -m bench.jobs` (10,000 items; `--quick`: 1,000, as CI runs it).
"""

from __future__ import annotations

import argparse
import statistics
import time

import httpx
import numpy as np
import orjson

from bench._table import header, row
from planner.examples import fig1_six_bars
from service.client import Client
from tests.live_server import free_port, nbar, start, start_redis, start_worker, stop


def _items(count: int) -> list[dict]:
    """`count` six-bar plan requests: the same start, goals along a closed random walk."""
    import planner

    p = fig1_six_bars()["connected"]
    linkage = planner.Linkage(p.lengths)
    rng = np.random.default_rng(7)
    items, theta = [], p.start.copy()
    while len(items) < count:
        step = theta + np.concatenate([[0.0], rng.normal(0.0, 0.3, p.lengths.size - 1)])
        goal = linkage.project(step)
        if linkage.residual(goal) <= 1e-12 and linkage.components(goal) == linkage.components(p.start):
            items.append({"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": goal.tolist()})
            theta = goal
    return items


def _throughput(url: str, items: list[dict]) -> dict:
    client = Client(url, timeout_s=600)
    began = time.perf_counter()
    job = client.submit("batch", {"operation": "plan", "items": items})
    client.wait(job)
    done = time.perf_counter()
    body = client.result(job, "ndjson")
    lines = [orjson.loads(line) for line in body.splitlines()]
    fetched = time.perf_counter()
    return {"rate": len(items) / (done - began), "ok": sum(line["status"] == 200 for line in lines),
            "fetch_s": fetched - done, "mb": len(body) / 1e6}


def _overhead(url: str, items: list[dict], runs: int = 20) -> tuple[float, float]:
    """Medians (s) of a plan as a job and as a direct POST on the same server."""
    direct, job = [], []
    with httpx.Client(base_url=url, timeout=60) as http:
        for k in range(runs):
            body = {**items[k], "max_step": 0.05 - 1e-4 * k}  # a new job id each time
            t = time.perf_counter()
            assert http.post("/v1/plan", json=body).status_code == 200
            direct.append(time.perf_counter() - t)
            t = time.perf_counter()
            jid = http.post("/v1/jobs", json={"operation": "plan", "request": {**body, "max_step": body["max_step"] - 5e-5}}).json()["id"]
            while http.get(f"/v1/jobs/{jid}").json()["status"] != "done":
                time.sleep(0.05)
            assert http.get(f"/v1/jobs/{jid}/result").status_code == 200
            job.append(time.perf_counter() - t)
    return statistics.median(job), statistics.median(direct)


def run(count: int) -> list[dict]:
    items = _items(count)
    rows = []
    port = free_port()
    server = start([nbar(), "serve", "--port", str(port), "--workers", "2"], port)
    try:
        rows.append({"setup": "embedded (nbar serve, 2 pool workers)", **_throughput(f"http://127.0.0.1:{port}", items)})
        job_s, direct_s = _overhead(f"http://127.0.0.1:{port}", items)
    finally:
        stop(server)
    redis, url = start_redis()
    try:
        port = free_port()
        api = start([nbar(), "serve", "--port", str(port), "--workers", "1"], port, env={"NBAR_JOBS_URL": url})
        try:
            for count_workers in (1, 2):
                procs = [start_worker(url, 1) for _ in range(count_workers)]
                try:
                    # a fresh id per run: the same items as another batch would be the same job
                    varied = [{**item, "max_step": 0.05 - 1e-6 * count_workers} for item in items]
                    measured = _throughput(f"http://127.0.0.1:{port}", varied)
                finally:
                    for proc in procs:
                        proc.terminate()
                        proc.wait(30)
                rows.append({"setup": f"Redis, {count_workers} nbar worker{'s' if count_workers > 1 else ''}", **measured})
        finally:
            stop(api)
    finally:
        redis.terminate()
        redis.wait(10)
    one = next(r["rate"] for r in rows if r["setup"] == "Redis, 1 nbar worker")
    for r in rows:
        r["ratio"] = r["rate"] / one
    return [{"count": count, "rows": rows, "job_s": job_s, "direct_s": direct_s}]


def table(result: list[dict]) -> str:
    res = result[0]
    lines = [f"{res['count']} six-bar plans in one batch", "",
             header("setup", "items per second (until done)", "against 1 Redis worker", "answered 200",
                    "fetching the lines, s", "lines, MB")]
    for r in res["rows"]:
        lines.append(row(r["setup"], f"{r['rate']:.0f}", f"{r['ratio']:.2f}", f"{r['ok']}/{res['count']}",
                         f"{r['fetch_s']:.2f}", f"{r['mb']:.0f}"))
    lines += ["", header("one six-bar plan (embedded server)", "median s"),
              row("POST /v1/plan", f"{res['direct_s']:.4f}"),
              row("as a job (submit, poll every 50 ms, fetch)", f"{res['job_s']:.4f}"),
              row("overhead of the job", f"{res['job_s'] - res['direct_s']:.4f}")]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="1,000 items (as CI runs it)")
    args = parser.parse_args()
    print(table(run(1000 if args.quick else 10_000)))


if __name__ == "__main__":
    main()
