"""Service settings from environment variables with the `NBAR_` prefix (pydantic-settings)."""

from __future__ import annotations

import os
from functools import lru_cache

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """NBAR_WORKERS, NBAR_QUEUE, NBAR_MAX_WAIT_S, NBAR_MAX_LINKS, NBAR_MAX_PLAN_CELLS, NBAR_MAX_REFINE_CELLS,
    NBAR_MAX_BODY_BYTES, NBAR_REQUEST_TIMEOUT_S, NBAR_REFINE_TIME_LIMIT_S, NBAR_REFINE_CACHE_SIZE,
    NBAR_REFINE_CACHE_BYTES, NBAR_REFINE_STEP_BYTES,
    NBAR_MAX_CONNECTIONS, NBAR_HEADER_TIMEOUT_S, NBAR_BODY_STALL_S, NBAR_SHUTDOWN_GRACE_S, NBAR_API_KEY,
    NBAR_CORS_ORIGINS (JSON list), NBAR_LOG_LEVEL;
    jobs: NBAR_JOBS_URL, NBAR_JOBS_TTL_S, NBAR_JOB_TIMEOUT_S, NBAR_MAX_BATCH_ITEMS, NBAR_BATCH_CHUNK_ITEMS,
    NBAR_JOBS_HEARTBEAT_S, NBAR_JOBS_OUTAGE_S, NBAR_MAX_BATCH_BYTES."""

    model_config = SettingsConfigDict(env_prefix="NBAR_", extra="ignore")

    workers: int = Field(default_factory=lambda: os.cpu_count() or 1, ge=1, le=256,
                         description="worker processes for planning and refinement")
    queue: int = Field(default=256, ge=0, le=10_000, description="most requests that may wait for a worker")
    max_wait_s: float = Field(default=2.0, gt=0, le=600,
                              description="longest expected wait for a worker before a request is refused (503 with "
                                          "Retry-After)")
    max_links: int = Field(default=20_000, ge=3, description="largest n accepted (413 past it)")
    max_plan_cells: int = Field(default=30_000_000, ge=1000,
                                description="largest samples x links of a path (413 past it; 240 MB as float64)")
    max_refine_cells: int = Field(default=250_000, ge=100, description="largest knots x links of a refinement (413 past it)")
    max_body_bytes: int = Field(default=256 * 2**20, ge=1024, description="largest request body (413 past it)")
    request_timeout_s: float = Field(default=120.0, gt=0, description="time limit of one request (504 past it)")
    refine_time_limit_s: float = Field(default=30.0, gt=0, description="largest time limit of a refinement")
    refine_cache_size: int = Field(default=8, ge=1, le=1000,
                                   description="Ipopt transcriptions kept per worker process (least recently used dropped)")
    refine_cache_bytes: int = Field(default=256 * 2**20, ge=0,
                                    description="bytes of Ipopt transcriptions kept per worker process (about 1 kB per "
                                                "link x knot)")
    refine_step_bytes: int = Field(default=512 * 2**20, ge=2**20,
                                   description="most bytes one Newton step of the structured solver may hold (Ipopt "
                                               "answers past it)")
    max_connections: int = Field(default=200, ge=1, description="open connections before new ones get 503")
    header_timeout_s: float = Field(default=10.0, gt=0, le=600, description="time a client has to send a request's head")
    body_stall_s: float = Field(default=30.0, gt=0, le=3600,
                                description="longest pause between two pieces of a request body (408 past it); "
                                            "answers are not timed: a slow reader gets them whole")
    shutdown_grace_s: float = Field(default=20.0, ge=0, le=600,
                                    description="on SIGTERM, how long in-flight requests may finish before workers stop")
    api_key: str | None = Field(default=None, description="when set, /v1 calls need 'Authorization: Bearer <key>'")
    cors_origins: list[str] = Field(default_factory=list, description="origins allowed by CORS")
    log_level: str = Field(default="INFO")
    jobs_url: str | None = Field(default=None, description="redis://host:port/db: jobs shared with `nbar worker`s "
                                                            "through Redis (default: in this process and its pool)")
    jobs_ttl_s: float = Field(default=3600.0, gt=0, description="how long a finished job and its answer are kept")
    job_timeout_s: float = Field(default=3600.0, gt=0, description="time limit of one chunk of a job once a worker runs it")
    max_batch_items: int = Field(default=100_000, ge=1, description="largest batch (413 past it)")
    batch_chunk_items: int = Field(default=100, ge=1, le=100_000, description="items a worker takes at a time")
    jobs_heartbeat_s: float = Field(default=10.0, gt=0, le=3600,
                                    description="seconds without a worker's heartbeat before its chunks run elsewhere")
    jobs_outage_s: float = Field(default=300.0, gt=0, le=86400,
                                 description="how long a worker waits for an unreachable Redis to store a finished chunk")
    max_batch_bytes: int = Field(default=2 * 2**30, ge=1024,
                                 description="largest ndjson batch body (413 past it); each line at most NBAR_MAX_BODY_BYTES")


@lru_cache
def get_settings() -> Settings:
    return Settings()
