"""A closed-loop HTTP/1.1 load generator on asyncio streams, as wrk runs one: `connections`
clients, each posting one body again and again on its own keep-alive connection (a new one when
the server closes it), for `seconds`; then every connection is dropped at once, as wrk's are,
with whatever requests were still waiting. Each answer's status, `Retry-After` and latency are
kept. What `bench.load` and the load tests run against a real `nbar serve` (beside
`service.launch`, which starts it), and a way to size a deployment against its own requests."""

from __future__ import annotations

import asyncio
import contextlib
import time
from dataclasses import dataclass

import numpy as np
import orjson

__all__ = ["Answer", "Run", "load"]


@dataclass(frozen=True)
class Answer:
    """One answer: its status (0: the connection failed or was closed without an answer), its
    `Retry-After` header (or None) and the seconds from sending the request to the whole answer."""

    status: int
    retry_after: str | None
    seconds: float


@dataclass(frozen=True)
class Run:
    """The answers of a run of `seconds` with `connections` clients."""

    connections: int
    seconds: float
    answers: list[Answer]

    @property
    def goodput(self) -> float:
        """Answers 200 per second."""
        return sum(a.status == 200 for a in self.answers) / self.seconds

    def statuses(self) -> dict[int, int]:
        out: dict[int, int] = {}
        for a in self.answers:
            out[a.status] = out.get(a.status, 0) + 1
        return out

    def percentile(self, q: float, status: int | None = 200) -> float:
        """The `q`-th percentile of the latencies (seconds) of the answers with `status` (None:
        all); nan when there are none."""
        lat = [a.seconds for a in self.answers if status is None or a.status == status]
        return float(np.percentile(lat, q)) if lat else float("nan")

    def longest(self) -> float:
        return max((a.seconds for a in self.answers), default=0.0)


def request_bytes(path: str, body: dict, host: str = "127.0.0.1") -> bytes:
    """A keep-alive POST of `body` as JSON."""
    data = orjson.dumps(body)
    return (f"POST {path} HTTP/1.1\r\nHost: {host}\r\nContent-Type: application/json\r\n"
            f"Content-Length: {len(data)}\r\n\r\n").encode() + data


async def _read_answer(reader: asyncio.StreamReader) -> tuple[int, str | None, bool]:
    """Status, Retry-After and whether the server closes the connection, the body read."""
    head = await reader.readuntil(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    status = int(lines[0].split(" ", 2)[1])
    headers = {}
    for line in lines[1:]:
        name, sep, value = line.partition(":")
        if sep:
            headers[name.strip().lower()] = value.strip()
    await reader.readexactly(int(headers.get("content-length", "0")))
    return status, headers.get("retry-after"), headers.get("connection", "").lower() == "close"


async def _client(port: int, request: bytes, answers: list[Answer]) -> None:
    writer: asyncio.StreamWriter | None = None
    try:
        while True:
            if writer is None:
                try:
                    reader, writer = await asyncio.open_connection("127.0.0.1", port, limit=1 << 24)
                except OSError:  # refused: the server is not listening (yet, or any more)
                    answers.append(Answer(0, None, 0.0))
                    await asyncio.sleep(0.01)
                    continue
            began = time.perf_counter()
            writer.write(request)
            try:
                status, retry_after, close = await _read_answer(reader)
            except (asyncio.IncompleteReadError, ConnectionError):
                answers.append(Answer(0, None, time.perf_counter() - began))
                close = True
            else:
                answers.append(Answer(status, retry_after, time.perf_counter() - began))
            if close:
                writer.close()
                writer = None
    finally:
        if writer is not None:
            writer.close()


async def _load(port: int, request: bytes, connections: int, seconds: float) -> Run:
    answers: list[Answer] = []
    clients = [asyncio.ensure_future(_client(port, request, answers)) for _ in range(connections)]
    await asyncio.sleep(seconds)
    for c in clients:
        c.cancel()
    for c in clients:
        with contextlib.suppress(asyncio.CancelledError, ConnectionError):
            await c
    return Run(connections, seconds, answers)


def load(port: int, path: str, body: dict, connections: int, seconds: float) -> Run:
    """Post `body` to `path` on 127.0.0.1:`port` from `connections` closed-loop clients for
    `seconds`, then drop every connection."""
    return asyncio.run(_load(port, request_bytes(path, body), connections, seconds))
