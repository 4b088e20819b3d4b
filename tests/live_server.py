"""The checkout the tests read (`ROOT`) and the sources `docker/Dockerfile` copies. Servers,
workers and Redis are started by the service's own helper, `service.launch`."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def dockerfile_sources() -> list[str]:
    """The sources `docker/Dockerfile` copies into the image (every `COPY` line's, in order)."""
    lines = (ROOT / "docker" / "Dockerfile").read_text().splitlines()
    return [src for line in lines if line.startswith("COPY ") for src in line.split()[1:-1]]
