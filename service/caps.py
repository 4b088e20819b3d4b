"""The work caps of a request, stated once and applied where the request is parsed: in the router
for small bodies (refused before a worker is used) and in the worker for large ones (which the
main process never parses)."""

from __future__ import annotations

from dataclasses import dataclass

from pydantic import BaseModel

import refine
from service.admission import BYTES_PER_LINK, Cost
from service.models import MechanismModel, PlotRequest, RefineRequest
from service.settings import Settings

#: The refinement a plot draws with `refine: true` (the refiner's defaults).
_PLOT_REFINE = refine.RefineOptions()


class TooLarge(Exception):
    """A request past a cap (413): `args[0]` says which, with the limit and the request's size."""


@dataclass(frozen=True)
class Caps:
    """max_links; max_plan_cells (samples x links of a path); max_refine_cells (knots x links);
    refine_time_limit_s (the largest time limit of a refinement)."""

    max_links: int
    max_plan_cells: int
    max_refine_cells: int
    refine_time_limit_s: float

    @classmethod
    def of(cls, settings: Settings) -> Caps:
        return cls(settings.max_links, settings.max_plan_cells, settings.max_refine_cells, settings.refine_time_limit_s)

    def links(self, n: int) -> int:
        """`n`, or `TooLarge` past `max_links`."""
        if n > self.max_links:
            raise TooLarge(f"`lengths` has {n} links, more than the {self.max_links} allowed (NBAR_MAX_LINKS)")
        return n

    def admit(self, req: BaseModel) -> dict:
        """Raise `TooLarge` past a cap; else the bounds of the work: `max_samples` of a path and,
        for a refinement (a plot's with `refine: true` too), its `time_limit_s`."""
        n = self.links(req.links)  # type: ignore[attr-defined]
        bounds: dict = {"max_samples": self.max_plan_cells // n}
        if isinstance(req, PlotRequest) and req.refine:
            self._refine_cells(_PLOT_REFINE.knots, n, "the plot's refinement has ")
            bounds["time_limit_s"] = min(_PLOT_REFINE.time_limit_s, self.refine_time_limit_s)
        if isinstance(req, RefineRequest):
            self._refine_cells(req.knots, n, "")
            if req.path is not None and len(req.path) * n > self.max_plan_cells:
                raise TooLarge(f"`path` has {len(req.path)} x {n} = {len(req.path) * n} angles, more than the "
                               f"{self.max_plan_cells} allowed (NBAR_MAX_PLAN_CELLS)")
            bounds["time_limit_s"] = min(req.time_limit_s, self.refine_time_limit_s)
        return bounds

    def _refine_cells(self, knots: int, n: int, what: str) -> None:
        cells = knots * n
        if cells > self.max_refine_cells:
            raise TooLarge(f"{what}`knots` x links = {knots} x {n} = {cells}, more than the {self.max_refine_cells} "
                           "allowed (NBAR_MAX_REFINE_CELLS): use fewer knots")


def cost_of(kind: str, body: BaseModel | bytes) -> Cost:
    """What the request of endpoint `kind` is expected to cost a worker (`service.admission`): by
    links (knots x links for a refinement), its kind told apart by obstacles and linkages; a large
    body, which the main process does not parse, as a kind of its own, by its links as its bytes
    tell them (`BYTES_PER_LINK`)."""
    if isinstance(body, bytes):
        return Cost(f"{kind}:large", len(body) / BYTES_PER_LINK)
    mechanism = getattr(body, "mechanism", None)
    tag = ":linkage" if mechanism is not None and not isinstance(mechanism, MechanismModel) else \
        ":obstacles" if getattr(body, "obstacles", None) else ""
    units = body.links  # type: ignore[attr-defined]
    if isinstance(body, RefineRequest):
        units *= body.knots
    return Cost(kind + tag, units)
