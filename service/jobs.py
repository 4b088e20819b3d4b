"""The work behind each endpoint, run in worker processes. Each job takes the endpoint's request
model (validated in the router, or by the command line) and returns `(body bytes, media type)`,
so serialisation happens off the event loop too. Domain errors propagate as PlannerError or
RefineError (ValueErrors carrying `field`), which the app answers 422; a ConstructionError (an
internal check) is answered 500.
"""

from __future__ import annotations

import numpy as np

import planner
import refine
from planner import drawing

from . import export
from .models import PlanRequest, PlotRequest, RefineRequest


def ping() -> bool:
    """Warm-up: importing this module in a worker loads numpy, CasADi and the packages."""
    return True


def configure_worker(refine_cache_size: int) -> None:
    """A worker process's initializer: the settings that live in the worker."""
    refine.set_cache_size(refine_cache_size)


def _plan(req: PlanRequest) -> planner.PlanResult:
    return planner.plan(req.lengths, req.start, req.goal, max_step=req.max_step, strategy=req.strategy)


def _refine_options(req: RefineRequest, time_limit_s: float) -> refine.RefineOptions:
    return refine.RefineOptions(knots=req.knots, max_step=req.max_step, time_limit_s=time_limit_s, solver=req.solver)


def _limits(req: RefineRequest) -> dict | None:
    return None if req.limits is None else req.limits.model_dump()


def plan_job(req: PlanRequest, fmt: str) -> tuple[bytes, str]:
    res = _plan(req)
    if fmt != "json" and res.path is not None:
        if fmt == "csv":
            return export.csv_bytes("s", refine.arc_parameter(res.path), res.path), export.CSV
        if fmt == "npy":
            return export.npy_bytes(refine.arc_parameter(res.path), res.path), export.NPY
        times, vel, acc = refine.unit_duration(res.path)
        return export.json_bytes(export.joint_trajectory(times, res.path, vel, acc)), export.JSON
    stats = dict(res.stats, strategy=res.strategy)
    return export.json_bytes({
        "exists": res.exists,
        "topology": {"kind": res.topology.kind, "long_links": list(res.topology.long_links)},
        "path": res.path,
        "moves": [{"kind": m.kind, "start": m.start, "end": m.end, "links": list(m.links)} for m in res.moves],
        "reason": res.reason,
        "stats": stats,
    }), export.JSON


def refine_job(req: RefineRequest, fmt: str, time_limit_s: float) -> tuple[bytes, str]:
    options = _refine_options(req, time_limit_s)
    if req.path is not None:
        out = refine.refine(req.lengths, req.path, options=options, limits=_limits(req), start=req.start, goal=req.goal)
    else:
        if req.start is None or req.goal is None:
            raise refine.PathError("give `path`, or both `start` and `goal` (the service plans first)")
        planned, result = refine.plan_and_refine(req.lengths, req.start, req.goal, strategy=req.strategy,
                                                 options=options, limits=_limits(req))
        if result is None:
            return export.json_bytes({"status": "no_path", "path": None, "times": None, "velocities": None,
                                      "accelerations": None, "metrics": {}, "message": planned.reason}), export.JSON
        out = result
    if fmt == "csv":
        return export.csv_bytes("t", out.times, out.path), export.CSV
    if fmt == "npy":
        return export.npy_bytes(out.times, out.path), export.NPY
    if fmt == "joint_trajectory":
        return export.json_bytes(export.joint_trajectory(out.times, out.path, out.velocities, out.accelerations)), export.JSON
    return export.json_bytes({"status": out.status, "path": out.path, "times": out.times,
                              "velocities": out.velocities, "accelerations": out.accelerations,
                              "metrics": out.metrics, "message": out.message}), export.JSON


def plot_job(req: PlotRequest, image: str) -> tuple[bytes, str]:
    """The planned motion drawn (`planner.drawing.problem_figure`), refined first if asked."""
    res = _plan(req)
    refined = None
    if res.path is not None and req.refine:
        refined = refine.refine(req.lengths, res.path, max_step=req.max_step)
    linkage = planner.Linkage(req.lengths)
    fig = drawing.problem_figure(linkage, np.asarray(req.start), np.asarray(req.goal), res,
                                 None if refined is None else refined.path,
                                 "" if refined is None else refined.status.value)
    return drawing.figure_bytes(fig, image), export.IMAGES[image]
