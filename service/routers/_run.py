"""Running a job in the pool and turning overload and time-outs into HTTP answers."""

from __future__ import annotations

from fastapi import HTTPException
from fastapi.responses import Response

from ..deps import SettingsDep
from ..workers import Overloaded, TimedOut, WorkerPool


def check_size(n: int, settings: SettingsDep) -> None:
    if n > settings.max_links:
        raise HTTPException(413, f"`lengths` has {n} links, more than the {settings.max_links} allowed (NBAR_MAX_LINKS)")


async def run(pool: WorkerPool, settings: SettingsDep, fn, *args) -> Response:
    try:
        body, media = await pool.run(settings.request_timeout_s, fn, *args)
    except Overloaded:
        raise HTTPException(503, "all workers are busy and the queue is full; retry shortly",
                            headers={"Retry-After": "1"}) from None
    except TimedOut:
        raise HTTPException(504, f"the request took longer than {settings.request_timeout_s:g} s (NBAR_REQUEST_TIMEOUT_S)") from None
    return Response(content=body, media_type=media)
