"""Large answers spooled from the worker through a RAM-backed file (`service.endpoints.spool`): the same
bytes as the in-process answer, nothing left behind after an answer, a timeout or a killed
server, and a client that leaves mid-stream."""

from __future__ import annotations

import io
import os
import subprocess
import sys

import httpx
import numpy as np
import pytest

from planner.random import random_problem
from service.endpoints import answers, spool
from service.launch import free_port, nbar, start, stop
from service.models import PlanRequest
from tests.test_faults import SLOW_ENV


def _leftovers(pid: int) -> list[str]:
    return [name for name in os.listdir(spool.directory()) if name.startswith(f"{spool.PREFIX}{pid}-")]


@pytest.fixture(scope="module")
def big_body():
    """A 3000-link plan: about 17 MB as npy, over `SPOOL_FROM`."""
    p = random_problem(3000, "connected", np.random.default_rng(3000))
    return {"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist()}


def test_a_spooled_answer_is_the_in_process_answer_and_leaves_nothing(big_body):
    direct = {fmt: answers.plan_job(PlanRequest.model_validate(big_body), fmt).body for fmt in ("npy", "csv")}
    assert len(direct["npy"]) >= spool.SPOOL_FROM
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port, env={"NBAR_WORKERS": "1"})
    try:
        for fmt in ("npy", "csv"):
            r = httpx.post(f"http://127.0.0.1:{port}/v1/plan", params={"format": fmt}, json=big_body, timeout=60)
            assert r.status_code == 200 and int(r.headers["content-length"]) == len(r.content)
            if fmt == "npy":
                np.testing.assert_array_equal(np.load(io.BytesIO(r.content)), np.load(io.BytesIO(direct["npy"])))
            else:
                assert r.content == direct["csv"]
            assert _leftovers(proc.pid) == []
        with httpx.stream("POST", f"http://127.0.0.1:{port}/v1/plan", params={"format": "npy"}, json=big_body,
                          timeout=60) as r:  # a client that leaves after the first piece
            next(r.iter_raw())
        assert _leftovers(proc.pid) == []
        assert httpx.get(f"http://127.0.0.1:{port}/readyz").status_code == 200
    finally:
        stop(proc)


def test_a_timed_out_export_leaves_no_file(slow_body):
    port = free_port()
    proc = start([nbar(), "serve", "--port", str(port)], port,
                 env={"NBAR_WORKERS": "1", "NBAR_REQUEST_TIMEOUT_S": "1", **SLOW_ENV})
    try:
        r = httpx.post(f"http://127.0.0.1:{port}/v1/refine", params={"format": "npy"}, json=slow_body, timeout=60)
        assert r.status_code == 504 and "its work was stopped" in r.json()["detail"]
        assert _leftovers(proc.pid) == []
    finally:
        stop(proc)


def test_sweep_removes_only_answers_of_servers_that_are_gone(tmp_path, monkeypatch):
    monkeypatch.setattr(spool, "directory", lambda: str(tmp_path))
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead = tmp_path / f"{spool.PREFIX}{int(gone.stdout)}-abc"
    mine = tmp_path / f"{spool.PREFIX}{os.getpid()}-def"
    other = tmp_path / "not-ours"
    for f in (dead, mine, other):
        f.write_bytes(b"x")
    assert spool.sweep() == 1
    assert not dead.exists() and mine.exists() and other.exists()


def test_a_full_spool_falls_back_to_the_pipe(big_body, tmp_path):
    """A spool that cannot take the answer (here: a directory, not a file) still answers, with
    the same bytes, and leaves nothing there."""
    req = PlanRequest.model_validate(big_body)
    blocked = tmp_path / "blocked"
    blocked.mkdir()
    answer = answers.plan_job(req, "npy", spool=str(blocked))
    assert not answer.spooled and answer.body == answers.plan_job(req, "npy").body
    spooled = answers.plan_job(req, "npy", spool=str(tmp_path / "answer"))
    assert spooled.spooled and spooled.body == b"" and spooled.size == (tmp_path / "answer").stat().st_size


@pytest.mark.parametrize("fmt", ["npy", "csv"])
def test_a_table_written_block_by_block_is_the_whole_table(big_body, tmp_path, fmt):
    """Joint angles take their 2 pi branch from the path's first row: each block must too."""
    body = {**big_body, "include": ["link_angles", "joint_angles", "pivots"]}
    req = PlanRequest.model_validate(body)
    direct = answers.plan_job(req, fmt).body
    spooled = answers.plan_job(req, fmt, spool=str(tmp_path / "answer"))
    assert spooled.spooled and (tmp_path / "answer").read_bytes() == direct
