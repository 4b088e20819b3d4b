"""The work behind each endpoint, run in worker processes. Each job takes the endpoint's request
model (validated in the router, or by the command line) and returns an `Answer` (body bytes,
media type, a refinement's status), so serialisation happens off the event loop too. Domain errors propagate as PlannerError or
RefineError (ValueErrors carrying `field`), which the app answers 422; a ConstructionError (an
internal check) is answered 500.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel

import planner
import refine
from planner import drawing

from . import export
from .body import validate
from .caps import Caps
from .models import PlanRequest, PlotRequest, RefineRequest, TopologyRequest


@dataclass(frozen=True)
class Answer:
    """A job's answer: the body bytes, their media type, and for a refinement its status."""

    body: bytes
    media: str
    status: str = ""


def ping(hold_s: float = 0.0) -> bool:
    """Warm-up: importing this module in a worker loads numpy, CasADi and the packages; holding
    the worker for `hold_s` lets the other pings reach the other workers."""
    time.sleep(hold_s)
    return True


def configure_worker(refine_cache_size: int) -> None:
    """A worker process's initializer: the settings that live in the worker."""
    refine.set_cache_size(refine_cache_size)


def topology_job(req: TopologyRequest) -> Answer:
    """The answer of /v1/topology: the C-space's structure and a report per configuration."""
    linkage = planner.Linkage(req.lengths)
    topo = linkage.topology
    reports = []
    for k, theta in enumerate(req.configurations or []):
        if len(theta) != linkage.n:
            raise planner.ConfigurationError(
                f"expected `configurations[{k}]` of shape ({linkage.n},), got ({len(theta)},)", "configurations")
        residual = float(linkage.residual(theta))
        valid = residual <= planner.INPUT_CLOSURE_TOL and topo.kind != "empty"
        reports.append({"valid": valid, "residual": residual, "component": int(linkage.components(theta)) if valid else 0})
    return Answer(export.json_bytes({"kind": topo.kind, "long_links": list(topo.long_links), "components": topo.components,
                                     "dimension": topo.dimension, "note": topo.note, "configurations": reports}),
                  export.JSON)


def _plan(req: PlanRequest, max_samples: int | None) -> planner.PlanResult:
    return planner.plan(req.lengths, req.start, req.goal, max_step=req.max_step, strategy=req.strategy,
                        max_samples=max_samples)


def _refine_options(req: RefineRequest, time_limit_s: float) -> refine.RefineOptions:
    return refine.RefineOptions(knots=req.knots, max_step=req.max_step, time_limit_s=time_limit_s, solver=req.solver)


def _limits(req: RefineRequest) -> dict | None:
    return None if req.limits is None else req.limits.model_dump()


def plan_job(req: PlanRequest, fmt: str, max_samples: int | None = None) -> Answer:
    """The answer of /v1/plan; past `max_samples` samples a `WorkLimitError` (413)."""
    res = _plan(req, max_samples)
    if fmt != "json" and res.path is not None:
        if fmt == "csv":
            return Answer(export.csv_bytes("s", refine.arc_parameter(res.path), res.path), export.CSV)
        if fmt == "npy":
            return Answer(export.npy_bytes(refine.arc_parameter(res.path), res.path), export.NPY)
        times, vel, acc = refine.unit_duration(res.path)
        return Answer(export.json_bytes(export.joint_trajectory(times, res.path, vel, acc)), export.JSON)
    stats = dict(res.stats, strategy=res.strategy)
    return Answer(export.json_bytes({
        "exists": res.exists,
        "topology": {"kind": res.topology.kind, "long_links": list(res.topology.long_links)},
        "path": res.path,
        "moves": [{"kind": m.kind, "start": m.start, "end": m.end, "links": list(m.links)} for m in res.moves],
        "reason": res.reason,
        "stats": stats,
    }), export.JSON)


def refine_job(req: RefineRequest, fmt: str, time_limit_s: float, max_samples: int | None = None) -> Answer:
    """The answer of /v1/refine (planning first, within `max_samples`, without a path)."""
    options = _refine_options(req, time_limit_s)
    if req.path is not None:
        out = refine.refine(req.lengths, req.path, options=options, limits=_limits(req), start=req.start, goal=req.goal)
    else:
        if req.start is None or req.goal is None:
            raise refine.PathError("give `path`, or both `start` and `goal` (the service plans first)")
        planned, result = refine.plan_and_refine(req.lengths, req.start, req.goal, strategy=req.strategy,
                                                 options=options, limits=_limits(req), max_samples=max_samples)
        if result is None:
            return Answer(export.json_bytes({"status": "no_path", "path": None, "times": None, "velocities": None,
                                             "accelerations": None, "metrics": {}, "message": planned.reason}),
                          export.JSON, "no_path")
        out = result
    status = out.status.value
    if fmt == "csv":
        return Answer(export.csv_bytes("t", out.times, out.path), export.CSV, status)
    if fmt == "npy":
        return Answer(export.npy_bytes(out.times, out.path), export.NPY, status)
    if fmt == "joint_trajectory":
        body = export.joint_trajectory(out.times, out.path, out.velocities, out.accelerations)
        return Answer(export.json_bytes(body), export.JSON, status)
    return Answer(export.json_bytes({"status": out.status, "path": out.path, "times": out.times,
                                     "velocities": out.velocities, "accelerations": out.accelerations,
                                     "metrics": out.metrics, "message": out.message}), export.JSON, status)


def plot_job(req: PlotRequest, image: str, max_samples: int | None = None) -> Answer:
    """The planned motion drawn (`planner.drawing.problem_figure`), refined first if asked."""
    res = _plan(req, max_samples)
    refined = None
    if res.path is not None and req.refine:
        refined = refine.refine(req.lengths, res.path, max_step=req.max_step)
    linkage = planner.Linkage(req.lengths)
    fig = drawing.problem_figure(linkage, np.asarray(req.start), np.asarray(req.goal), res,
                                 None if refined is None else refined.path,
                                 "" if refined is None else refined.status.value)
    return Answer(drawing.figure_bytes(fig, image), export.IMAGES[image])


#: endpoint -> its request model
MODELS: dict[str, type[BaseModel]] = {"topology": TopologyRequest, "plan": PlanRequest, "refine": RefineRequest,
                                      "plot": PlotRequest}


def request_job(kind: str, body: BaseModel | bytes, fmt: str, caps: Caps) -> Answer:
    """The answer of endpoint `kind` for `body`: a validated request, or the raw bytes of a large
    one (validated here, in the worker, so the main process never parses it); the caps are
    applied either way."""
    req = body if isinstance(body, BaseModel) else validate(MODELS[kind], body)
    bounds = caps.admit(req)
    if isinstance(req, TopologyRequest):
        return topology_job(req)
    if isinstance(req, RefineRequest):
        return refine_job(req, fmt, bounds["time_limit_s"], bounds["max_samples"])
    if isinstance(req, PlotRequest):
        return plot_job(req, fmt, bounds["max_samples"])
    assert isinstance(req, PlanRequest), type(req)
    return plan_job(req, fmt, bounds["max_samples"])
