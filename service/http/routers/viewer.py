"""GET /: the viewer page (static HTML, CSS and JavaScript shipped in the package, no CDN)."""

from __future__ import annotations

from importlib.resources import files

from fastapi import APIRouter
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

STATIC = files("service") / "static"

router = APIRouter(tags=["viewer"])


@router.get("/", include_in_schema=False)
def index() -> FileResponse:
    return FileResponse(str(STATIC / "index.html"), media_type="text/html")


def static_files() -> StaticFiles:
    """The page's CSS and JavaScript, mounted at /static."""
    return StaticFiles(directory=str(STATIC))
