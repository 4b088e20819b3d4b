"""The checkout the tests read (`ROOT`), the sources `docker/Dockerfile` copies, and whether the
compiled core is required (`REQUIRE_COMPILED`: NBAR_REQUIRE_COMPILED=1, as `.ci/run` sets). Servers,
workers and Redis are started by the service's own helper, `service.launch`."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REQUIRE_COMPILED = os.environ.get("NBAR_REQUIRE_COMPILED") == "1"


def dockerfile_sources() -> list[str]:
    """The sources `docker/Dockerfile` copies from the build context (every `COPY` line's but those
    from another stage, in order)."""
    lines = (ROOT / "docker" / "Dockerfile").read_text().splitlines()
    return [src for line in lines if line.startswith("COPY ") and "--from=" not in line for src in line.split()[1:-1]]
