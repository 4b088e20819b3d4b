"""Jobs the pool tests run in worker processes (importable there by name): a job that holds its
worker, one that leaves a mark when it runs, and one that runs until it is called off."""

from __future__ import annotations

import time
from pathlib import Path

from planner import clock


def hold(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def mark(path: str) -> str:
    Path(path).write_text("ran")
    return path


def until_called_off(limit_s: float, path: str) -> float:
    """Spin until the work is called off (or `limit_s`); write the seconds it ran to `path`."""
    began = time.monotonic()
    while not clock.called_off() and time.monotonic() - began < limit_s:
        time.sleep(0.005)
    ran = time.monotonic() - began
    Path(path).write_text(repr(ran))
    return ran
