"""A small client of a running service's jobs (standard library only): submit a request or a
batch, follow its progress, fetch the result, cancel.

    client = Client("http://127.0.0.1:8000")
    lines = client.batch("plan", [body, ...], progress=lambda done, total: ...)  # one dict per item, in order
"""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.request
from collections.abc import Callable
from typing import Any

#: Seconds between polls of a job's status.
POLL_S = 0.2


class JobError(RuntimeError):
    """The service refused a submission or the job failed or was cancelled: `status`, `detail`."""

    def __init__(self, status: int, detail: Any) -> None:
        super().__init__(f"{status}: {detail}")
        self.status, self.detail = status, detail


class Client:
    """The jobs of the service at `url` (`api_key` when it sets NBAR_API_KEY)."""

    def __init__(self, url: str, api_key: str | None = None, timeout_s: float = 60.0) -> None:
        self.url, self.api_key, self.timeout_s = url.rstrip("/"), api_key, timeout_s

    def _call(self, method: str, path: str, body: Any = None) -> tuple[int, bytes]:
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.url + path, data=data, method=method)
        if data is not None:
            req.add_header("Content-Type", "application/json")
        if self.api_key:
            req.add_header("Authorization", f"Bearer {self.api_key}")
        try:
            with urllib.request.urlopen(req, timeout=self.timeout_s) as res:
                return res.status, res.read()
        except urllib.error.HTTPError as exc:
            raw = exc.read()
            try:
                detail = json.loads(raw).get("detail", raw.decode())
            except ValueError:
                detail = raw.decode(errors="replace")
            raise JobError(exc.code, detail) from None

    def submit(self, operation: str, request: dict) -> str:
        """The id of the job doing `operation` on `request` (a batch's request: `{"operation", "items"}`)."""
        return json.loads(self._call("POST", "/v1/jobs", {"operation": operation, "request": request})[1])["id"]

    def status(self, job: str) -> dict:
        return json.loads(self._call("GET", f"/v1/jobs/{job}")[1])

    def wait(self, job: str, progress: Callable[[int, int], None] | None = None) -> dict:
        """Poll until the job finishes; `progress(done, total)` after each poll. Raises `JobError`
        unless it is done."""
        while True:
            st = self.status(job)
            if progress is not None:
                progress(st["progress"]["done"], st["progress"]["total"])
            if st["status"] == "done":
                return st
            if st["status"] in ("failed", "cancelled"):
                raise JobError(500 if st["error"] is None else st["error"].get("status", 500),
                               st["error"] or f"the job was {st['status']}")
            time.sleep(POLL_S)

    def result(self, job: str, format: str = "json") -> bytes:
        return self._call("GET", f"/v1/jobs/{job}/result?format={format}")[1]

    def cancel(self, job: str) -> dict:
        return json.loads(self._call("DELETE", f"/v1/jobs/{job}")[1])

    def batch(self, operation: str, items: list[dict], progress: Callable[[int, int], None] | None = None) -> list[dict]:
        """Each item's line (`{"index", "status", "answer" | "error"}`), in item order."""
        job = self.submit("batch", {"operation": operation, "items": items})
        self.wait(job, progress)
        return [json.loads(line) for line in self.result(job, "ndjson").splitlines() if line]
