"""Jobs benchmark, side by side in one run on the same items: a batch of six-bar plans (the
paper's Fig. 1 connected six-bar, goals along a random walk in its component)

- directly: `planner.plan` in a loop in this process on the same items (the baseline, measured
  just before and just after each batch and the two averaged per item, since a shared machine's
  speed drifts);
- the cost per item by stage, in this process: parsing and validating the body, resolving the
  description, the plan, the answer's series and report, packing it for the store; and again on
  the compiled core's numpy twins (`planner.core.reference()`);
- through the embedded default (`nbar serve --workers 1`: one worker process) and through
  Redis with one `nbar worker` (one child process), then two: items per second from
  submission until done (long polls), against the direct loop, and the fetch of all its lines;
  three batches per setup (`--rounds`), the median of their ratios shown;
- the stored answers' bytes against their ndjson (Redis's memory before and after the batch);
- one small job against the direct call on the same server, both with the standard-library
  client of `service.cli.client`: submit, a long poll (`GET /v1/jobs/{id}?wait=`), fetch;
  medians of 30.

Run: `python -m bench.jobs` (10,000 items, 3 rounds; `--quick`: 1,000 items, 1 round, as CI runs
it; `--items N`, `--rounds R`).
`python -m bench.jobs --large 100000`: one 100,000-item batch through Redis on two workers, its
items streamed as ndjson, with Redis's and the API's peak memory while its lines are fetched.
"""

from __future__ import annotations

import argparse
import statistics
import time
import urllib.request
from collections.abc import Callable

import numpy as np
import orjson
import redis as redis_lib

import planner
from bench._cli import exit_on_sigterm
from bench._table import header, row
from planner import core
from planner.examples import fig1_six_bars
from service.body import validate
from service.caps import Caps
from service.cli.client import Client
from service.endpoints.answers import _plan, plan_answer, resolve
from service.jobqueue import scripts
from service.jobqueue.packing import Packer
from service.launch import free_port, group_cpu_s, nbar, start, start_redis, start_worker, stop
from service.models import PlanRequest
from service.settings import Settings


def _items(count: int) -> list[dict]:
    """`count` six-bar plan requests: the same start, goals along a closed random walk."""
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


def _direct(items: list[dict]) -> tuple[float, float]:
    """Items per second of `planner.plan` in a loop (arrays made beforehand), and its CPU
    milliseconds per item."""
    arrays = [(np.array(i["lengths"]), np.array(i["start"]), np.array(i["goal"])) for i in items]
    began, cpu = time.perf_counter(), time.process_time()
    for lengths, start_, goal in arrays:
        planner.plan(lengths, start_, goal)
    return len(items) / (time.perf_counter() - began), (time.process_time() - cpu) * 1e3 / len(items)


def _rounds(items: list[dict], rounds: int, measure: Callable[[list[dict]], dict]) -> dict:
    """`rounds` runs of `measure` on `items` (each round's a new job: its items' `max_step` moved
    by a nanoradian), each with the direct loop on the same items just before and just after it
    (its rate and CPU from the two runs' mean time per item); the round whose rate against the
    direct loop is the median, with every round's ratio in `ratios`. A shared machine's speed
    drifts by a third within seconds: pairs measured side by side, and their median, hold."""
    done = []
    for r in range(rounds):
        varied = [{**item, "max_step": item.get("max_step", 0.05) - 1e-9 * (r + 1)} for item in items]
        before, cpu_before = _direct(varied)
        row = measure(varied)
        after, cpu_after = _direct(varied)
        direct = 2.0 / (1.0 / before + 1.0 / after)
        done.append({**row, "direct": direct, "direct_cpu": (cpu_before + cpu_after) / 2.0, "ratio": row["rate"] / direct})
    done.sort(key=lambda row: row["ratio"])
    return {**done[len(done) // 2], "ratios": [row["ratio"] for row in done]}


def _stages(items: list[dict]) -> dict[str, float]:
    """Milliseconds per item of each stage of a batch item, in this process."""
    caps = Caps.of(Settings())
    raws = [orjson.dumps(i) for i in items]
    t0 = time.perf_counter()
    reqs = [validate(PlanRequest, raw) for raw in raws]
    t1 = time.perf_counter()
    problems = [(caps.admit(r), resolve(r)) for r in reqs]
    t2 = time.perf_counter()
    paths = [_plan(problem, req, bounds["max_samples"]).path for req, (bounds, problem) in zip(reqs, problems, strict=True)]
    t3 = time.perf_counter()
    for (_, problem), path in zip(problems, paths, strict=True):
        problem.describe(path)
    t4 = time.perf_counter()
    answers = [plan_answer(r)[1] for r in reqs]
    chunk = Settings().batch_chunk_items  # packed a chunk at a time, as a worker packs them
    t5 = time.perf_counter()
    for lo in range(0, len(answers), chunk):
        packer = Packer()
        for k, answer in enumerate(answers[lo:lo + chunk], lo):
            packer.add({"index": k, "status": 200, "answer": answer})
        packer.pack(lines=True)
    t6 = time.perf_counter()
    per = 1e3 / len(items)
    return {"parse and validate": (t1 - t0) * per, "caps and resolve": (t2 - t1) * per, "plan": (t3 - t2) * per,
            "series, limits, report": (t4 - t3) * per, "pack": (t6 - t5) * per}


def _throughput(url: str, items: list[dict], groups: list[int]) -> dict:
    """The batch's rate, and the CPU milliseconds per item its service used (every process of
    the process groups `groups`: the API, its pool or the workers and their children, Redis)."""
    client = Client(url, timeout_s=600)
    cpu = sum(group_cpu_s(g) for g in groups)
    began = time.perf_counter()
    job = client.submit("batch", {"operation": "plan", "items": items})
    client.wait(job)
    done = time.perf_counter()
    cpu_ms = (sum(group_cpu_s(g) for g in groups) - cpu) * 1e3 / len(items)
    body = client.result(job, "ndjson")
    lines = [orjson.loads(line) for line in body.splitlines()]
    fetched = time.perf_counter()
    return {"rate": len(items) / (done - began), "ok": sum(line["status"] == 200 for line in lines),
            "fetch_s": fetched - done, "ndjson": len(body), "job": job, "cpu_ms": cpu_ms}


def _overhead(url: str, items: list[dict], runs: int = 30) -> tuple[float, float]:
    """Medians (s) of a plan as a job through `service.cli.client.Client` (submit, a long poll,
    fetch) and as a direct POST /v1/plan with the same standard-library client."""
    client = Client(url, timeout_s=60)
    direct, job = [], []
    for k in range(runs):
        body = {**items[k], "max_step": 0.05 - 1e-4 * k}  # a new job id each time
        t = time.perf_counter()
        client.request("POST", "/v1/plan", body)
        direct.append(time.perf_counter() - t)
        t = time.perf_counter()
        jid = client.submit("plan", {**body, "max_step": body["max_step"] - 5e-5})
        client.wait(jid)
        client.result(jid)
        job.append(time.perf_counter() - t)
    return statistics.median(job), statistics.median(direct)


def _redis_bytes(url: str) -> int:
    return int(redis_lib.Redis.from_url(url).info("memory")["used_memory"])


def _stored_answers(url: str, job: str) -> int:
    """Bytes of a job's packed answers in Redis."""
    client = redis_lib.Redis.from_url(url)
    outs = scripts.keys(job)[2]
    return sum(client.hstrlen(outs, k) for k in client.hkeys(outs))


def run(count: int, rounds: int) -> dict:
    items = _items(count)
    stages = _stages(items[: min(count, 2000)])
    if core.kernels() is not None:
        with core.reference():
            reference = _stages(items[: min(count, 2000)])
    else:
        reference = dict.fromkeys(stages, float("nan"))
    rows = []
    port = free_port()
    server = start([nbar(), "serve", "--port", str(port), "--workers", "1"], port)
    try:
        rows.append({"setup": "embedded (nbar serve, 1 pool worker)",
                     **_rounds(items, rounds, lambda varied: _throughput(f"http://127.0.0.1:{port}", varied, [server.pid]))})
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
                groups = [api.pid, redis.pid, *(proc.pid for proc in procs)]

                def measure(varied: list[dict]) -> dict:
                    before = _redis_bytes(url)
                    measured = _throughput(f"http://127.0.0.1:{port}", varied, groups)
                    return {**measured, "grew": _redis_bytes(url) - before, "stored": _stored_answers(url, measured["job"])}

                try:  # a fresh id per round and setup: the same items as another batch would be the same job
                    shifted = [{**item, "max_step": 0.05 - 1e-6 * count_workers} for item in items]
                    measured = _rounds(shifted, rounds, measure)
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
    return {"count": count, "rounds": rounds, "stages": stages, "reference": reference, "rows": rows, "job_s": job_s,
            "direct_s": direct_s}


def table(res: dict) -> str:
    rounds = f"{res['rounds']} rounds per setup" if res["rounds"] > 1 else "one round per setup"
    lines = [f"{res['count']} six-bar plans in one batch, {rounds}, each with the direct loop just before and after it; "
             "the median round", "",
             header("setup", "items per second (until done)", "direct loop, items/s", "against the direct loop",
                    "every round's ratio",
                    "CPU ms per item: direct loop / service (ratio)", "answered 200",
                    "fetching the lines, s", "lines, MB", "answers in Redis, MB (x the lines)", "Redis grew, MB")]
    for r in res["rows"]:
        stored = f"{r['stored'] / 1e6:.1f} ({r['stored'] / r['ndjson']:.2f}x)" if "stored" in r else "-"
        grew = f"{r['grew'] / 1e6:.1f}" if "grew" in r else "-"
        cpu = f"{r['direct_cpu']:.2f} / {r['cpu_ms']:.2f} ({r['direct_cpu'] / r['cpu_ms']:.2f})"
        lines.append(row(r["setup"], f"{r['rate']:.0f}", f"{r['direct']:.0f}", f"{r['ratio']:.2f}",
                         " ".join(f"{x:.2f}" for x in r["ratios"]), cpu, f"{r['ok']}/{res['count']}",
                         f"{r['fetch_s']:.2f}", f"{r['ndjson'] / 1e6:.0f}", stored, grew))
    total = sum(res["stages"].values())
    lines += ["", header("stage of one item (in one process)", f"ms per item ({core.CORE} core)", "share",
                         "numpy reference ms per item")]
    for name, ms in res["stages"].items():
        lines.append(row(name, f"{ms:.3f}", f"{ms / total:.0%}", f"{res['reference'][name]:.3f}"))
    lines.append(row("all stages", f"{total:.3f}", "100%", f"{sum(res['reference'].values()):.3f}"))
    lines += ["", header("one six-bar plan (embedded server)", "median ms"),
              row("POST /v1/plan", f"{res['direct_s'] * 1e3:.1f}"),
              row("as a job (service.cli.client: submit, long poll, fetch)", f"{res['job_s'] * 1e3:.1f}"),
              row("overhead of the job", f"{(res['job_s'] - res['direct_s']) * 1e3:.1f}")]
    return "\n".join(lines)


def _rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as fh:
        return next(int(line.split()[1]) for line in fh if line.startswith("VmRSS:")) / 1024


def run_large(count: int, workers: int = 2) -> dict:
    """A batch of `count` six-bar plans through Redis with `workers` `nbar worker`s, its items
    streamed as ndjson; the time to done, Redis's memory once done, and the API's and Redis's
    peak resident memory while the lines are fetched (sampled every 50 ms)."""
    import threading

    items = _items(count)
    redis, url = start_redis()
    port = free_port()
    api = start([nbar(), "serve", "--port", str(port), "--workers", "1"], port, env={"NBAR_JOBS_URL": url})
    procs = [start_worker(url, 1) for _ in range(workers)]
    try:
        client = Client(f"http://127.0.0.1:{port}", timeout_s=600)
        began = time.perf_counter()
        job = client.submit_items("plan", items)
        submitted = time.perf_counter()
        client.wait(job)
        done = time.perf_counter()
        info = redis_lib.Redis.from_url(url).info("memory")
        peaks = {"api": _rss_mb(api.pid), "redis": _rss_mb(redis.pid)}
        stop_sampling = threading.Event()

        def sample() -> None:
            while not stop_sampling.wait(0.05):
                for name, pid in (("api", api.pid), ("redis", redis.pid)):
                    peaks[name] = max(peaks[name], _rss_mb(pid))

        sampler = threading.Thread(target=sample)
        sampler.start()
        t = time.perf_counter()
        size, lines, ok = 0, 0, 0
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/v1/jobs/{job}/result?format=ndjson", timeout=600) as res:
            for line in res:
                size += len(line)
                lines += 1
                ok += line.startswith(b'{"index":') and b'"status":200' in line[:40]
        fetched = time.perf_counter() - t
        stop_sampling.set()
        sampler.join()
        return {"count": count, "workers": workers, "submit_s": submitted - began, "run_s": done - submitted,
                "rate": count / (done - began), "lines": lines, "ok": ok, "ndjson": size, "fetch_s": fetched,
                "redis_used": info["used_memory"], "redis_peak_rss": peaks["redis"], "api_peak_rss": peaks["api"],
                "stored": _stored_answers(url, job)}
    finally:
        for proc in procs:
            proc.terminate()
            proc.wait(30)
        stop(api)
        redis.terminate()
        redis.wait(10)


def table_large(r: dict) -> str:
    return "\n".join([
        f"{r['count']} six-bar plans through Redis, {r['workers']} nbar workers, items streamed as ndjson", "",
        header("measure", "value"),
        row("submitting (ndjson stream), s", f"{r['submit_s']:.1f}"),
        row("running to done, s", f"{r['run_s']:.1f}"),
        row("items per second (submission to done)", f"{r['rate']:.0f}"),
        row("lines fetched, answered 200", f"{r['lines']}, {r['ok']}"),
        row("ndjson fetched, MB; seconds", f"{r['ndjson'] / 1e6:.0f}; {r['fetch_s']:.1f}"),
        row("answers stored in Redis, MB (x the ndjson)", f"{r['stored'] / 1e6:.0f} ({r['stored'] / r['ndjson']:.2f}x)"),
        row("Redis used_memory once done, MB", f"{r['redis_used'] / 1e6:.0f}"),
        row("peak RSS while fetched: Redis, MB", f"{r['redis_peak_rss']:.0f}"),
        row("peak RSS while fetched: the API, MB", f"{r['api_peak_rss']:.0f}")])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="1,000 items (as CI runs it)")
    parser.add_argument("--items", type=int, default=None, help="items in the batch (default 10,000)")
    parser.add_argument("--rounds", type=int, default=None, help="batches per setup (default 3; --quick: 1)")
    parser.add_argument("--large", type=int, default=None, metavar="N",
                        help="instead: one batch of N items through Redis on 2 workers, with memory while fetched")
    args = parser.parse_args()
    exit_on_sigterm()
    if args.large:
        print(table_large(run_large(args.large)))
        return
    print(table(run(args.items or (1000 if args.quick else 10_000), args.rounds or (1 if args.quick else 3))))


if __name__ == "__main__":
    main()
