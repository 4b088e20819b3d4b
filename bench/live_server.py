"""Starting and stopping a real `nbar serve` on a free loopback port, and finding its processes
(from /proc), for the live, fault and browser tests, `bench.load` and `bench.faults`."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(cmd: list[str], port: int, env: dict | None = None, ready: str = "/readyz") -> subprocess.Popen:
    """Run `cmd` in its own process group and wait (up to 90 s) until `ready` answers 200."""
    proc = subprocess.Popen(cmd, cwd=ROOT, env={**os.environ, **(env or {})},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"{cmd} exited with {proc.returncode}")
        try:
            if httpx.get(f"http://127.0.0.1:{port}{ready}", timeout=1).status_code == 200:
                return proc
        except httpx.HTTPError:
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
    """The `nbar` script of the running interpreter's environment."""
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
