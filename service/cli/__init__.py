"""The `nbar` command line: `serve` (the HTTP service), `worker` (runs jobs from Redis),
`plan FILE` and `refine FILE` (a JSON problem in the request format; JSON, CSV, JointTrajectory,
motor CSV or .npy out), `batch FILE` (many requests, on a service or here, one JSON line per
item), and `demo` (plans and refines the paper's Fig. 1 six-bars, writes figures and a CSV, and
says where)."""

from __future__ import annotations

import argparse
import concurrent.futures
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ValidationError

import planner
import refine
from service.endpoints.export import FORMATS
from service.models import PlanRequest, PlotRequest, RefineRequest


class Progress:
    """Elapsed time of a long step on stderr, updated twice a second (only on a terminal)."""

    def __init__(self, label: str) -> None:
        self.label, self.began, self.done = label, time.perf_counter(), threading.Event()

    def __enter__(self) -> Progress:
        if sys.stderr.isatty():
            threading.Thread(target=self._tick, daemon=True).start()
        else:
            sys.stderr.write(f"{self.label}...\n")
        return self

    def _tick(self) -> None:
        while not self.done.wait(0.5):
            sys.stderr.write(f"\r{self.label}... {time.perf_counter() - self.began:.1f} s")
            sys.stderr.flush()

    def __exit__(self, *exc) -> None:
        self.done.set()
        sys.stderr.write(f"\r{self.label}: {time.perf_counter() - self.began:.2f} s\n")


class ItemProgress:
    """`label: done/total items, rate` on stderr: rewritten in place on a terminal, else a line
    at most every 5 s."""

    def __init__(self, label: str) -> None:
        self.label, self.began, self.last = label, time.perf_counter(), 0.0

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if not sys.stderr.isatty() and now - self.last < 5.0 and done < total:
            return
        self.last = now
        rate = done / max(now - self.began, 1e-9)
        end = "\n" if done >= total or not sys.stderr.isatty() else ""
        sys.stderr.write(f"\r{self.label}: {done}/{total} items ({100 * done / max(total, 1):.0f} %), {rate:.0f}/s{end}")
        sys.stderr.flush()


def _read(path: str, model: type[BaseModel]) -> Any:
    """The JSON problem in `path`, validated by the endpoint's request model (unknown keys,
    missing fields and values out of range are refused as the HTTP API refuses them)."""
    try:
        with open(path, "rb") as fh:
            text = fh.read()
    except OSError as exc:
        raise SystemExit(f"nbar: cannot read {path}: {exc}") from None
    try:
        return model.model_validate_json(text)
    except ValidationError as exc:
        lines = [f"  {'.'.join(str(x) for x in e['loc']) or '(top level)'}: {e['msg']}" for e in exc.errors()[:20]]
        raise SystemExit(f"nbar: {path} is not a valid {model.__name__} (the /v1 request format):\n" + "\n".join(lines)) from None


def _write(args: argparse.Namespace, body: bytes) -> None:
    if args.output:
        Path(args.output).write_bytes(body)
        sys.stderr.write(f"wrote {args.output}\n")
    else:
        sys.stdout.write(body.decode())
        if not body.endswith(b"\n"):
            sys.stdout.write("\n")


def _plan(args: argparse.Namespace) -> int:
    from service.endpoints.answers import plan_job

    req = _read(args.file, PlanRequest)
    with Progress("planning"):
        answer = plan_job(req, args.format)
    _write(args, answer.body)
    return 0


def _refine(args: argparse.Namespace) -> int:
    from service.endpoints.answers import refine_job

    req = _read(args.file, RefineRequest)
    with Progress("planning and refining" if req.path is None else "refining"):
        answer = refine_job(req, args.format, req.time_limit_s, None, args.joints, args.joint)
    _write(args, answer.body)
    return 0


def _batch_items(path: str, operation: str | None) -> tuple[str, Any]:
    """A batch file: a JSON list of request bodies, `{"operation", "items"}`, or JSON lines."""
    try:
        text = Path(path).read_bytes()
    except OSError as exc:
        raise SystemExit(f"nbar: cannot read {path}: {exc}") from None
    import orjson

    try:
        data = orjson.loads(text)
    except orjson.JSONDecodeError:
        try:
            data = [orjson.loads(line) for line in text.splitlines() if line.strip()]
        except orjson.JSONDecodeError as exc:
            raise SystemExit(f"nbar: {path} is neither JSON nor JSON lines: {exc}") from None
    if isinstance(data, dict):
        return operation or data.get("operation", "plan"), data.get("items")
    if not isinstance(data, list):
        raise SystemExit(f"nbar: {path} must hold a list of request bodies, or {{\"operation\", \"items\"}}")
    return operation or "plan", data


def _batch(args: argparse.Namespace) -> int:
    operation, items = _batch_items(args.file, args.operation)
    progress = ItemProgress(f"{operation} batch")
    if args.url:
        from service.cli.client import Client, JobError

        try:
            body = Client(args.url, args.api_key).batch_ndjson(operation, items, progress)
        except JobError as exc:
            print(f"nbar: error: {exc}", file=sys.stderr)
            return 2
    else:
        body = _run_batch_here(operation, items, args.workers, progress)
    _write(args, body)
    return 0


def _run_batch_here(operation: str, items: list, workers: int | None, progress: ItemProgress) -> bytes:
    """The batch's lines, run in a local pool of `workers` processes, chunk by chunk, in order,
    by the jobs' policy (`service.jobqueue.policy`: a chunk whose process dies runs again)."""
    import multiprocessing

    import orjson
    import pebble

    from service.body import InvalidBody
    from service.caps import Caps, TooLarge
    from service.jobqueue import policy, work
    from service.settings import Settings

    settings = Settings()
    caps = Caps.of(settings)
    try:
        prepared = work.prepare(orjson.dumps({"operation": "batch", "request": {"operation": operation, "items": items}}),
                                caps, settings.max_batch_items, settings.batch_chunk_items)
    except InvalidBody as exc:
        where = "; ".join(f"{'.'.join(str(x) for x in e['loc'][2:]) or 'the batch'}: {e['msg']}" for e in exc.detail)
        raise SystemExit(f"nbar: not a valid batch: {where}") from None
    except TooLarge as exc:
        raise SystemExit(f"nbar: {exc.args[0]}") from None
    out: list[bytes] = [b""] * len(prepared.chunks)
    deaths = [0] * len(prepared.chunks)
    done = 0
    with pebble.ProcessPool(max_workers=workers or settings.workers, context=multiprocessing.get_context("spawn")) as pool:
        def schedule(k: int) -> concurrent.futures.Future:
            return pool.schedule(work.run_chunk, args=(operation, prepared.chunks[k], k * prepared.chunk_size, True, caps))

        futures = {schedule(k): k for k in range(len(prepared.chunks))}
        progress(0, prepared.total)
        while futures:
            finished, _ = concurrent.futures.wait(futures, return_when=concurrent.futures.FIRST_COMPLETED)
            for future in finished:
                k = futures.pop(future)
                try:
                    out[k] = work.unpacked(future.result().body)
                except pebble.ProcessExpired:
                    deaths[k] += 1
                    if deaths[k] > policy.RETRIES:
                        raise SystemExit(f"nbar: {policy.died()['detail']}") from None
                    futures[schedule(k)] = k
                    continue
                done += policy.items_in(prepared.total, prepared.chunk_size, k)
                progress(done, prepared.total)
    return b"".join(out)


def _worker(args: argparse.Namespace) -> int:
    from service.jobqueue.worker import main as worker_main

    return worker_main(args.threads)


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from service.http.app import create_app
    from service.http.protocol import HeaderTimeoutProtocol
    from service.settings import Settings

    overrides = {"workers": args.workers} if args.workers else {}
    settings = Settings(**overrides)
    app = create_app(settings)
    HeaderTimeoutProtocol.header_timeout_s = settings.header_timeout_s
    HeaderTimeoutProtocol.max_connections = settings.max_connections

    class Server(uvicorn.Server):
        """On SIGTERM (or Ctrl-C) the pool starts draining at once: new jobs get 503, running
        ones have the grace period; uvicorn waits a little longer for their answers, then the
        lifespan stops every worker."""

        def handle_exit(self, sig, frame) -> None:
            pool = app.state.pool
            if pool is not None:
                pool.begin_shutdown(settings.shutdown_grace_s)
            super().handle_exit(sig, frame)

    # idle keep-alive connections close after 5 s, a request head must arrive within
    # NBAR_HEADER_TIMEOUT_S, and past `max_connections` open connections new ones get 503 (the
    # protocol and the app's door, not uvicorn's limit_concurrency)
    config = uvicorn.Config(app, host=args.host, port=args.port, log_level="warning", timeout_keep_alive=5,
                            http=HeaderTimeoutProtocol,
                            timeout_graceful_shutdown=int(settings.shutdown_grace_s) + 5)
    Server(config).run()
    return 0


def _demo(args: argparse.Namespace) -> int:
    from planner.examples import fig1_six_bars
    from planner.mechanism import Problem
    from service.endpoints.answers import plot_job
    from service.endpoints.export import csv_bytes

    out = sys.stdout
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    out.write("nbar demo: the two six-bars of the paper's Fig. 1 (same base, slightly different lengths)\n")
    out.write("goal = start mirrored across the base line\n\n")
    for name, problem in fig1_six_bars().items():
        topo = planner.topology(problem.lengths)
        out.write(f"== six-bar '{name}'\n")
        out.write(f"   lengths   {np.array2string(problem.lengths, precision=3)}\n")
        out.write(f"   topology  {topo.kind}, long links {list(topo.long_links)}, "
                  f"{topo.components} component(s), dimension {topo.dimension}\n")
        for strategy in planner.STRATEGIES:
            res = planner.plan(problem.lengths, problem.start, problem.goal, max_step=args.max_step, strategy=strategy)
            seconds = res.stats["seconds"]
            if not res.exists:
                out.write(f"   [{strategy}] NO PATH ({seconds * 1e3:.2f} ms): {res.reason}\n")
                break
            assert res.path is not None  # a path exists
            out.write(f"   [{strategy}] path found: {res.path.shape[0]} samples, {len(res.moves)} move(s), "
                      f"{seconds * 1e3:.2f} ms\n")
            for move in res.moves:
                out.write(f"      {move.kind:<18} samples {move.start:>4}..{move.end:<4} links {list(move.links)}\n")
        if res.exists:
            with Progress("   refining"):
                fine = refine.refine(problem.lengths, res.path, max_step=args.max_step,
                                     limits={"velocity": 1.0, "acceleration": 2.0})
            m = fine.metrics
            out.write(f"   [refine] {fine.status}: smoothness {m['smoothness_before']:.1f} -> {m['smoothness_after']:.1f}, "
                      f"largest kink {m['max_kink_before']:.3f} -> {m['max_kink_after']:.3f} rad, "
                      f"{fine.path.shape[0]} samples timed over {fine.times[-1]:.2f} s\n")
            csv = folder / f"six_bar_{name}.csv"
            described = Problem.of({"lengths": problem.lengths.tolist(), "start": problem.start.tolist(),
                                    "goal": problem.goal.tolist()})
            csv.write_bytes(csv_bytes(*described.columns("t", fine.times, fine.path)))
            out.write(f"   wrote {csv}\n")
        png = plot_job(PlotRequest(lengths=problem.lengths.tolist(), start=problem.start.tolist(),
                                   goal=problem.goal.tolist(), max_step=args.max_step, refine=bool(res.exists)), "png").body
        figure = folder / f"six_bar_{name}.png"
        figure.write_bytes(png)
        out.write(f"   wrote {figure}\n\n")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="nbar", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="plan and refine the paper's Fig. 1 six-bars; write figures and CSVs")
    demo.add_argument("--max-step", type=float, default=planner.DEFAULT_MAX_STEP,
                      help=f"radians between samples (default {planner.DEFAULT_MAX_STEP:g})")
    demo.add_argument("--out", default="nbar-demo", help="folder for the figures and CSVs (default ./nbar-demo)")
    demo.set_defaults(run=_demo)
    serve = sub.add_parser("serve", help="run the HTTP service with uvicorn")
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    serve.add_argument("--workers", type=int, default=None, help="worker processes (default NBAR_WORKERS or the cores)")
    serve.set_defaults(run=_serve)
    worker = sub.add_parser("worker", help="take jobs from Redis (NBAR_JOBS_URL) and run them")
    worker.add_argument("--threads", type=int, default=None, help="chunks at a time (default NBAR_WORKERS or the cores)")
    worker.set_defaults(run=_worker)
    batch = sub.add_parser("batch", help="run a batch of requests (a JSON list, {operation, items} or JSON lines): "
                                         "on a service with --url, else here; one JSON line per item out")
    batch.add_argument("file")
    batch.add_argument("--operation", choices=["plan", "refine", "topology"], default=None,
                       help="the items' endpoint (default: the file's, else plan)")
    batch.add_argument("--url", default=None, help="submit to the service at URL (e.g. http://127.0.0.1:8000)")
    batch.add_argument("--api-key", default=None, help="the service's NBAR_API_KEY, if it sets one")
    batch.add_argument("--workers", type=int, default=None, help="local processes (default NBAR_WORKERS or the cores)")
    batch.add_argument("--output", "-o", default=None, help="write the lines here instead of standard output")
    batch.set_defaults(run=_batch)
    for name, fn in (("plan", _plan), ("refine", _refine)):
        cmd = sub.add_parser(name, help=f"{name} the JSON problem in FILE (the /v1/{name} request format)")
        cmd.add_argument("file")
        cmd.add_argument("--format", choices=FORMATS, default="json", help="npy needs --output")
        cmd.add_argument("--output", "-o", default=None, help="write here instead of standard output")
        if name == "refine":
            cmd.add_argument("--joints", default=None, help="joint_trajectory: the joints to export (comma-separated)")
            cmd.add_argument("--joint", default=None, help="motor_csv: the joint to export")
        cmd.set_defaults(run=fn)
    args = parser.parse_args(argv)
    if getattr(args, "format", None) == "npy" and not args.output:
        parser.error("--format npy writes a binary file: give --output FILE")
    try:
        return args.run(args)
    except planner.FieldError as exc:  # the planner's and the refiner's input errors
        print(f"nbar: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
