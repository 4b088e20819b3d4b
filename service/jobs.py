"""The work behind each endpoint, run in worker processes; each returns `(body bytes, media type)`
so serialisation happens off the event loop too. Domain errors propagate as PlannerError or
RefineError (ValueErrors), which the app answers 422."""

from __future__ import annotations

import numpy as np

import planner
import refine
from refine._paths import arc_length
from refine._timing import unit_duration

from . import export


def ping() -> bool:
    """Warm-up: importing this module in a worker loads numpy, CasADi and the packages."""
    return True


def _move_list(moves) -> list[dict]:
    return [{"kind": m.kind, "start": m.start, "end": m.end, "links": list(m.links)} for m in moves]


def _arc_parameter(path: np.ndarray) -> np.ndarray:
    s = arc_length(path)
    return s / s[-1] if s[-1] > 0 else np.linspace(0.0, 1.0, path.shape[0])


def plan_job(body: dict, fmt: str) -> tuple[bytes, str]:
    res = planner.plan(body["lengths"], body["start"], body["goal"], max_step=body.get("max_step", 0.05),
                       strategy=body.get("strategy", "fast"))
    if fmt != "json" and res.exists:
        if fmt == "csv":
            return export.csv_bytes("s", _arc_parameter(res.path), res.path), export.CSV
        if fmt == "npy":
            return export.npy_bytes(_arc_parameter(res.path), res.path), export.NPY
        times, vel, acc = unit_duration(res.path)
        return export.json_bytes(export.joint_trajectory(times, res.path, vel, acc)), export.JSON
    stats = {k: v for k, v in res.stats.items()}
    stats["strategy"] = res.strategy
    return export.json_bytes({
        "exists": res.exists,
        "topology": {"kind": res.topology.kind, "long_links": list(res.topology.long_links)},
        "path": res.path,
        "moves": _move_list(res.moves),
        "reason": res.reason,
        "stats": stats,
    }), export.JSON


def refine_job(body: dict, fmt: str, time_limit_s: float) -> tuple[bytes, str]:
    lengths = body["lengths"]
    options = dict(knots=body.get("knots", 64), max_step=body.get("max_step", 0.05),
                   time_limit_s=time_limit_s, limits=body.get("limits"))
    if body.get("path") is not None:
        out = refine.refine(lengths, body["path"], start=body.get("start"), goal=body.get("goal"), **options)
    else:
        if body.get("start") is None or body.get("goal") is None:
            raise refine.PathError("give `path`, or both `start` and `goal` (the service plans first)")
        planned, out = refine.plan_and_refine(lengths, body["start"], body["goal"],
                                              strategy=body.get("strategy", "fast"), **options)
        if out is None:
            return export.json_bytes({"status": "no_path", "path": None, "times": None, "velocities": None,
                                      "accelerations": None, "metrics": {}, "message": planned.reason}), export.JSON
    if fmt == "csv":
        return export.csv_bytes("t", out.times, out.path), export.CSV
    if fmt == "npy":
        return export.npy_bytes(out.times, out.path), export.NPY
    if fmt == "joint_trajectory":
        return export.json_bytes(export.joint_trajectory(out.times, out.path, out.velocities, out.accelerations)), export.JSON
    return export.json_bytes({"status": out.status, "path": out.path, "times": out.times,
                              "velocities": out.velocities, "accelerations": out.accelerations,
                              "metrics": out.metrics, "message": out.message}), export.JSON


def plot_job(body: dict, image: str) -> tuple[bytes, str]:
    from .plots import plot_problem

    return plot_problem(body, image)
