"""A job's record (its status and progress, the API's `GET /v1/jobs/{id}` shape) and its id,
derived from the request so that the same request twice is one job."""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from enum import StrEnum
from typing import get_args

from service.models import ItemOperation

#: The operations a batch's items may have (`models.ItemOperation`).
ITEM_OPERATIONS: tuple[str, ...] = get_args(ItemOperation)
#: What a job can do: an endpoint's work, or a batch of one endpoint's requests.
OPERATIONS = (*ITEM_OPERATIONS, "batch")


class JobStatus(StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    DONE = "done"
    FAILED = "failed"
    CANCELLED = "cancelled"


#: The statuses a job does not leave.
FINAL = (JobStatus.DONE, JobStatus.FAILED, JobStatus.CANCELLED)


def job_id(canonical: bytes) -> str:
    """The id of a submission given as canonical JSON (sorted keys): 32 hex digits of SHA-256."""
    return hashlib.sha256(canonical).hexdigest()[:32]


def _iso(t: float | None) -> str | None:
    return None if t is None else datetime.fromtimestamp(t, UTC).isoformat(timespec="milliseconds")


@dataclass
class JobRecord:
    """A job: `operation` (for a batch, its items' `item_operation`), `status`, progress (`done`
    of `total` items, `stage`), times (Unix seconds), `error` (`{"status", "detail"}` of a failed
    single job), and how its items are split (`chunks` of `chunk_size`)."""

    id: str
    operation: str
    item_operation: str
    total: int
    chunks: int
    chunk_size: int
    status: str = JobStatus.QUEUED
    done: int = 0
    stage: str = "queued"
    created: float = 0.0
    started: float | None = None
    finished: float | None = None
    error: dict | None = field(default=None)

    @property
    def batch(self) -> bool:
        return self.operation == "batch"

    def view(self) -> dict:
        """The API's answer of `GET /v1/jobs/{id}`."""
        return {"id": self.id, "operation": self.operation, "status": str(self.status),
                "progress": {"done": self.done, "total": self.total, "stage": self.stage},
                "created": _iso(self.created), "started": _iso(self.started), "finished": _iso(self.finished),
                "error": self.error}

    def fields(self) -> dict:
        """Every field (for a store)."""
        return asdict(self)
