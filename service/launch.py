"""Starting and stopping a real `nbar serve`, `nbar worker`s and a `redis-server` of their own on
free loopback ports, and finding their processes (from /proc): what the live, fault, browser and
job tests and the benchmarks that measure a running service (`bench.load`, `bench.faults`,
`bench.jobs`) start.

What runs is what ships: with `NBAR_BIN` set (`.ci/run` sets it to the `nbar` script of a
fresh environment where the built wheel, not the source tree, is installed), that script;
else the `nbar` of the running interpreter's environment. Every process starts in `RUN_DIR`, a
folder outside any checkout, so nothing is imported from a source tree by accident."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

__all__ = ["RUN_DIR", "free_port", "group_cpu_s", "in_group", "nbar", "start", "start_redis", "start_worker", "stop",
           "workers"]

#: Where the servers and workers run: outside the tree.
RUN_DIR = Path(tempfile.gettempdir())


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(cmd: list[str], port: int, env: dict | None = None, ready: str = "/readyz") -> subprocess.Popen:
    """Run `cmd` in its own process group and wait (up to 90 s) until `ready` answers 200."""
    proc = subprocess.Popen(cmd, cwd=RUN_DIR, env={**os.environ, **(env or {})},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"{cmd} exited with {proc.returncode}")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}{ready}", timeout=1) as answer:
                if answer.status == 200:
                    return proc
        except OSError:  # refused, reset, timed out, or an HTTP error status (not ready yet)
            pass
        time.sleep(0.3)
    stop(proc)
    raise RuntimeError(f"{cmd} did not become ready on port {port}")


def stop(proc: subprocess.Popen) -> None:
    os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)


def nbar() -> str:
    """The `nbar` script under test: `NBAR_BIN` when set (the installed wheel's), else the
    running interpreter's environment's."""
    shipped = os.environ.get("NBAR_BIN")
    if shipped:
        return shipped
    return shutil.which("nbar", path=str(Path(sys.executable).parent)) or "nbar"


def _stat(pid: str) -> list[str] | None:
    """Fields of /proc/<pid>/stat after the command name (state, ppid, pgrp, ...), or None."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()
    except OSError:
        return None


def in_group(pgid: int) -> list[int]:
    """Live processes of process group `pgid` (a server started by `start` leads its own)."""
    return [int(p) for p in os.listdir("/proc") if p.isdigit()
            and (f := _stat(p)) is not None and int(f[2]) == pgid and f[0] != "Z"]


def group_cpu_s(pgid: int) -> float:
    """CPU seconds (user and system) used so far by the live processes of process group `pgid`."""
    ticks = os.sysconf("SC_CLK_TCK")
    total = 0
    for pid in in_group(pgid):
        fields = _stat(str(pid))
        if fields is not None:
            total += int(fields[11]) + int(fields[12])
    return total / ticks


def workers(server: int) -> list[int]:
    """The worker processes of the server with pid `server` (its spawned children)."""
    found = []
    for pid in in_group(server):
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as fh:
                if b"spawn_main" in fh.read():
                    found.append(pid)
        except OSError:
            pass
    return found


def start_redis(port: int | None = None, aof_dir: Path | None = None) -> tuple[subprocess.Popen, str]:
    """A `redis-server` of its own on a free loopback port (or `port`), ready: (its process, its
    URL). No persistence, or with `aof_dir` an append-only file there, written at every change
    (a server started again on the same folder has every acknowledged write). Stop it with
    `proc.terminate()`."""
    import redis

    port = port or free_port()
    persist = ["--appendonly", "no", "--dir", tempfile.gettempdir()] if aof_dir is None else \
        ["--appendonly", "yes", "--appendfsync", "always", "--dir", str(aof_dir)]
    proc = subprocess.Popen(["redis-server", "--port", str(port), "--bind", "127.0.0.1", "--save", "", *persist],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    client = redis.Redis(port=port)
    deadline = time.monotonic() + 10
    while True:
        try:
            client.ping()
            return proc, f"redis://127.0.0.1:{port}/0"
        except (redis.ConnectionError, redis.exceptions.BusyLoadingError):
            if time.monotonic() > deadline or proc.poll() is not None:
                proc.kill()
                raise RuntimeError("redis-server did not start") from None
            time.sleep(0.05)


def start_worker(url: str, threads: int = 1, env: dict | None = None) -> subprocess.Popen:
    """`nbar worker` on the Redis at `url`, in its own process group, once it says it runs."""
    proc = subprocess.Popen([nbar(), "worker", "--threads", str(threads)], cwd=RUN_DIR,
                            env={**os.environ, "NBAR_JOBS_URL": url, **(env or {})}, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    line = proc.stderr.readline().decode()  # type: ignore[union-attr]
    if "nbar worker:" not in line:
        proc.kill()
        raise RuntimeError(f"nbar worker did not start: {line!r}")
    return proc
