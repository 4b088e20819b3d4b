"""The ASGI app of the contract, `service.app:app` (built by `service.http.app.create_app`)."""

from __future__ import annotations

from service.http.app import app, create_app

__all__ = ["app", "create_app"]
