"""A small client of a running service's jobs (standard library only): submit a request or a
batch, follow its progress, fetch the result, cancel.

    client = Client("http://127.0.0.1:8000")
    lines = client.batch("plan", [body, ...], progress=lambda done, total: ...)  # one dict per item, in order

`wait` long-polls (`GET /v1/jobs/{id}?wait=`), so a job's answer is fetched as soon as it is
done; `batch` streams its items as ndjson lines, so no single JSON body holds them all. Requests
reuse one kept-alive connection per thread (a new connection costs about 0.3 ms on loopback);
one that the service closed while idle is opened again and the request sent once more (every
request here may be repeated: a job's id comes from its request). A `503` with `Retry-After`
(the service past its wait bound, shutting down, or its Redis away) is sent again after the
seconds it asks, for up to `retry_for_s` in all; a streamed batch is not (its lines are gone).
"""

from __future__ import annotations

import http.client
import json
import threading
import time
import urllib.parse
from collections.abc import Callable, Iterable, Iterator
from typing import Any

#: Seconds one long poll of a job's status may wait on the service.
LONG_POLL_S = 20.0
#: Items per piece of a batch's streamed ndjson body.
STREAM_ITEMS = 500


class JobError(RuntimeError):
    """The service refused a submission or the job failed or was cancelled: `status`, `detail`."""

    def __init__(self, status: int, detail: Any) -> None:
        super().__init__(f"{status}: {detail}")
        self.status, self.detail = status, detail


class _Refused(Exception):
    """A `503` with `Retry-After`: the error to raise if it is not retried, and the seconds asked."""

    def __init__(self, error: JobError, retry_after_s: int) -> None:
        super().__init__(str(error))
        self.error, self.retry_after_s = error, retry_after_s


class Client:
    """The jobs of the service at `url` (`api_key` when it sets NBAR_API_KEY); a `503` with
    `Retry-After` is retried for up to `retry_for_s` seconds (0: never)."""

    def __init__(self, url: str, api_key: str | None = None, timeout_s: float = 60.0, retry_for_s: float = 30.0) -> None:
        self.url, self.api_key, self.timeout_s, self.retry_for_s = url.rstrip("/"), api_key, timeout_s, retry_for_s
        parts = urllib.parse.urlsplit(self.url)
        if parts.scheme not in ("http", "https") or not parts.hostname:
            raise ValueError(f"the service's URL must be http://host[:port] or https://..., got {url!r}")
        self._connection_class = http.client.HTTPSConnection if parts.scheme == "https" else http.client.HTTPConnection
        self._netloc, self._prefix = parts.netloc, parts.path
        self._local = threading.local()

    def _connection(self, timeout_s: float, fresh: bool) -> http.client.HTTPConnection:
        conn = getattr(self._local, "conn", None)
        if conn is None or fresh:
            if conn is not None:
                conn.close()
            conn = self._local.conn = self._connection_class(self._netloc, timeout=timeout_s)
        else:
            conn.timeout = timeout_s
            if conn.sock is not None:
                conn.sock.settimeout(timeout_s)
        return conn

    def close(self) -> None:
        """Close this thread's connection (the next request opens another)."""
        conn = getattr(self._local, "conn", None)
        if conn is not None:
            conn.close()
            self._local.conn = None

    def request(self, method: str, path: str, body: Any = None, lines: Iterable[bytes] | None = None,
                timeout_s: float | None = None) -> tuple[int, bytes]:
        """`method path` on the service: (status, body bytes); `body` sent as JSON, or `lines` streamed
        as an ndjson body (chunked). A `503` with `Retry-After` is sent again after that long while
        `retry_for_s` lasts (not a stream). Raises `JobError` for an error status."""
        give_up = time.monotonic() + self.retry_for_s
        while True:
            try:
                return self._request(method, path, body, lines, timeout_s)
            except _Refused as refused:
                wait = refused.retry_after_s
                if lines is not None or time.monotonic() + wait > give_up:
                    raise refused.error from None
                time.sleep(wait)

    def _request(self, method: str, path: str, body: Any, lines: Iterable[bytes] | None,
                 timeout_s: float | None) -> tuple[int, bytes]:
        headers = {}
        if lines is not None:
            headers["Content-Type"] = "application/x-ndjson"
        elif body is not None:
            headers["Content-Type"] = "application/json"
        if self.api_key:
            headers["Authorization"] = f"Bearer {self.api_key}"
        data = None if body is None else json.dumps(body).encode()
        for attempt in (0, 1):
            conn = self._connection(timeout_s or self.timeout_s, fresh=attempt > 0 or lines is not None)
            reused = conn.sock is not None
            try:
                if lines is not None:
                    conn.request(method, self._prefix + path, body=iter(lines), headers=headers, encode_chunked=True)
                else:
                    conn.request(method, self._prefix + path, body=data, headers=headers)
                res = conn.getresponse()
                raw = res.read()
                break
            except (http.client.RemoteDisconnected, BrokenPipeError, ConnectionResetError):
                conn.close()
                if attempt or not reused:  # only a kept connection gone stale is retried (a stream has its own)
                    raise
            except BaseException:
                conn.close()
                raise
        if res.will_close:
            conn.close()
        if res.status >= 400:
            try:
                detail = json.loads(raw).get("detail", raw.decode())
            except (ValueError, AttributeError):
                detail = raw.decode(errors="replace")
            retry_after = res.getheader("Retry-After", "")
            if res.status == 503 and retry_after.isdigit():
                raise _Refused(JobError(res.status, detail), int(retry_after))
            raise JobError(res.status, detail)
        return res.status, raw

    def submit(self, operation: str, request: dict) -> str:
        """The id of the job doing `operation` on `request` (a batch's request: `{"operation", "items"}`)."""
        return json.loads(self.request("POST", "/v1/jobs", {"operation": operation, "request": request})[1])["id"]

    def submit_items(self, operation: str, items: Iterable[dict]) -> str:
        """The id of the batch doing `operation` on `items`, streamed as ndjson lines."""
        def pieces() -> Iterator[bytes]:
            piece: list[bytes] = []
            for item in items:
                piece.append(json.dumps(item).encode() + b"\n")
                if len(piece) == STREAM_ITEMS:
                    yield b"".join(piece)
                    piece = []
            if piece:
                yield b"".join(piece)

        return json.loads(self.request("POST", f"/v1/jobs?operation={operation}", lines=pieces())[1])["id"]

    def status(self, job: str, wait_s: float = 0.0) -> dict:
        """The job's status; with `wait_s`, once it has finished or after that long (a long poll)."""
        query = f"?wait={wait_s:g}" if wait_s else ""
        return json.loads(self.request("GET", f"/v1/jobs/{job}{query}", timeout_s=self.timeout_s + wait_s)[1])

    def wait(self, job: str, progress: Callable[[int, int], None] | None = None) -> dict:
        """Long-poll until the job finishes; `progress(done, total)` after each answer (at least
        every `LONG_POLL_S`). Raises `JobError` unless it is done."""
        while True:
            st = self.status(job, LONG_POLL_S if progress is None else min(LONG_POLL_S, 1.0))
            if progress is not None:
                progress(st["progress"]["done"], st["progress"]["total"])
            if st["status"] == "done":
                return st
            if st["status"] in ("failed", "cancelled"):
                raise JobError(500 if st["error"] is None else st["error"].get("status", 500),
                               st["error"] or f"the job was {st['status']}")

    def result(self, job: str, format: str = "json") -> bytes:
        return self.request("GET", f"/v1/jobs/{job}/result?format={format}")[1]

    def cancel(self, job: str) -> dict:
        return json.loads(self.request("DELETE", f"/v1/jobs/{job}")[1])

    def batch(self, operation: str, items: list[dict], progress: Callable[[int, int], None] | None = None) -> list[dict]:
        """Each item's line (`{"index", "status", "answer" | "error"}`), in item order."""
        return [json.loads(line) for line in self.batch_ndjson(operation, items, progress).splitlines() if line]

    def batch_ndjson(self, operation: str, items: list[dict], progress: Callable[[int, int], None] | None = None) -> bytes:
        """The batch's lines as the service sends them (ndjson, in item order), unparsed."""
        job = self.submit_items(operation, items)
        self.wait(job, progress)
        return self.result(job, "ndjson")
