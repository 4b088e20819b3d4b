"""How a chunk of a job runs, one policy for every runner: the embedded backend (the service's
own pool), `nbar worker` (Redis) and a local `nbar batch`.

- A chunk is `chunk_size` consecutive items (NBAR_BATCH_CHUNK_ITEMS), the unit a worker takes.
- A worker process holds `AT_HAND` chunks: the one it runs and the next, handed over already
  (through the embedded pool's queue, or fetched from Redis by a second thread of `nbar worker`),
  so that it starts that one as soon as it ends the other (the round trip between two chunks
  cost a tenth of a six-bar batch's time when it left the process idle; `python -m bench.jobs`).
- A chunk whose process dies (killed, out of memory) runs again, up to `RETRIES` more times;
  then the job fails with `died()`. A pool that is full is waited for, never counted as a try.
- A chunk past its time limit (NBAR_JOB_TIMEOUT_S, counted once a worker runs it) fails the
  job with `timed_out()`; its work is stopped.
- A running chunk looks for a cancel every `CANCEL_POLL_S`, and a cancelled chunk stops at once
  (its process is killed).
- A job's stage is `queued`, then the operation (a single request) or `items` (a batch) while it
  runs, then its final status.
"""

from __future__ import annotations

#: Chunks a worker process holds at a time: the one it runs and the next.
AT_HAND = 2
#: Runs of one chunk after its process died, before the job fails.
RETRIES = 3
#: Seconds between a running chunk's checks for a cancel (`nbar worker`).
CANCEL_POLL_S = 0.2


def items_in(total: int, chunk_size: int, k: int) -> int:
    """How many items chunk `k` holds."""
    return max(0, min(chunk_size, total - k * chunk_size))


def running_stage(batch: bool, item_operation: str) -> str:
    return "items" if batch else item_operation


def timed_out(timeout_s: float) -> dict:
    """A failed job's error when a chunk ran past its time limit."""
    return {"status": 504, "detail": f"a chunk ran longer than {timeout_s:g} s (NBAR_JOB_TIMEOUT_S); its work was stopped"}


def died() -> dict:
    """A failed job's error when the processes running a chunk died `RETRIES + 1` times."""
    return {"status": 503, "detail": f"the processes running a chunk died {RETRIES + 1} times"}


def shut_down() -> dict:
    """A failed job's error when the service stopped while it ran (the embedded backend)."""
    return {"status": 503, "detail": "the service shut down while the job ran"}


__all__ = ["AT_HAND", "CANCEL_POLL_S", "RETRIES", "died", "items_in", "running_stage", "shut_down", "timed_out"]
