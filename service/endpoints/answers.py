"""The work behind each endpoint, run in worker processes. Each job takes the endpoint's request
model (validated in the router, or by the command line) and returns an `Answer` (body bytes,
media type, a refinement's status), so serialisation happens off the event loop too. Domain errors propagate as PlannerError or
RefineError (ValueErrors carrying `field`), which the app answers 422; a ConstructionError (an
internal check) is answered 500.
"""

from __future__ import annotations

import contextlib
import gc
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from pydantic import BaseModel

import planner
import refine
from planner import drawing
from planner.linkages.problem import LinkageProblem
from planner.mechanism import Problem, problem_of
from service.body import validate
from service.caps import Caps
from service.endpoints import export
from service.endpoints.spool import SPOOL_FROM, remove
from service.models import EXAMPLE_GOAL, EXAMPLE_LENGTHS, EXAMPLE_START, PlanRequest, PlotRequest, RefineRequest, TopologyRequest
from service.settings import Settings

#: Numbers per row block of a spooled table.
TABLE_BLOCK = 1 << 16


@dataclass(frozen=True)
class Answer:
    """A job's answer: the body bytes, their media type, and for a refinement its status; or,
    for a large export written to the file `spooled` (`service.endpoints.spool`), no body and its size."""

    body: bytes
    media: str
    status: str = ""
    spooled: str = ""
    size: int = 0


def ping(hold_s: float = 0.0) -> bool:
    """Warm-up: importing this module in a worker loads numpy, CasADi and the packages, and one
    plan of the API's example six-bar, answered as JSON, runs the plan's code once (a fresh
    worker's first plans took a tenth longer); holding the worker for `hold_s` lets the other
    pings reach the other workers."""
    example = PlanRequest(lengths=EXAMPLE_LENGTHS, start=EXAMPLE_START, goal=EXAMPLE_GOAL)
    export.json_bytes(plan_answer(example)[1])
    time.sleep(hold_s)
    return True


def worker_args(settings: Settings) -> tuple[int, int, int]:
    """`configure_worker`'s arguments from the settings."""
    return settings.refine_cache_size, settings.refine_cache_bytes, settings.refine_step_bytes


def configure_worker(refine_cache_size: int, refine_cache_bytes: int, refine_step_bytes: int) -> None:
    """A worker process's initializer: the settings that live in the worker; then what the imports
    made is frozen out of the garbage collector's generations (it lives on: collections between
    jobs need not scan it)."""
    refine.set_cache_size(refine_cache_size, refine_cache_bytes)
    refine.set_step_bytes(refine_step_bytes)
    gc.collect()
    gc.freeze()


#: The fields of a request that describe its problem (`planner.mechanism.Problem.of`).
DESCRIPTION = {"lengths", "mechanism", "units", "include", "obstacles", "clearance", "link_width", "actuated", "start", "goal"}


#: A resolved request: a single loop's or a linkage's problem.
AnyProblem = Problem | LinkageProblem


def resolve(req: BaseModel) -> AnyProblem:
    """The request's problem: its description's fields as plain data, resolved by the mechanism
    model (`planner.mechanism.problem_of`: a single loop's `Problem` or a `LinkageProblem`)."""
    return problem_of(req.model_dump(include=DESCRIPTION, exclude_none=True))


def _single_loop(problem: AnyProblem, what: str) -> Problem:
    """`problem`, which must be a single loop's: a linkage's is a 422 saying what it cannot do yet."""
    if isinstance(problem, LinkageProblem):
        raise planner.OptionError(f"{what} of a linkage given by joints and links is not available yet (plan and "
                                  "topology are); give a single loop as `pivots`", "mechanism")
    return problem


def topology_answer(req: TopologyRequest) -> dict:
    """/v1/topology's answer as a dict: the C-space's structure (a linkage's circuits) and a report
    per configuration."""
    plain = req.model_dump(include=DESCRIPTION | {"configurations"}, exclude_none=True)
    problem = problem_of(plain)
    if isinstance(problem, LinkageProblem):
        return problem.topology(plain.get("configurations") or [])
    return {**problem.topology(plain.get("configurations") or []), **problem.describe(None)}


def _plan(problem: AnyProblem, req: PlanRequest | RefineRequest, max_samples: int | None) -> Any:
    """The plan of a resolved request (`Problem.plan` or `LinkageProblem.plan`)."""
    return problem.plan(req.max_step, req.strategy, max_samples, req.search_seconds, req.resolution)


def _refine_options(req: RefineRequest, time_limit_s: float) -> refine.RefineOptions:
    return refine.RefineOptions(knots=req.knots, max_step=req.max_step, time_limit_s=time_limit_s, solver=req.solver)


def _no_times(fmt: str) -> None:
    if fmt in export.TIMED:
        raise planner.OptionError(f"a plan has no times, so `format={fmt}` would invent a duration: refine it with "
                                  "`limits` (POST /v1/refine) for a timed trajectory", "query.format")


def plan_answer(req: PlanRequest, max_samples: int | None = None, described: bool = True) -> tuple[AnyProblem, dict]:
    """/v1/plan's answer as a dict (angles in the request's units; arrays as numpy); without
    `described`, only names and units, no series, limits or report (a CSV or npy export
    computes its own columns)."""
    problem = resolve(req)
    return problem, _plan_dict(problem, _plan(problem, req, max_samples), described)


def _plan_dict(problem: AnyProblem, res: Any, described: bool = True) -> dict:
    """`plan_answer`'s dict of the plan `res` of `problem`."""
    if isinstance(problem, LinkageProblem):
        return problem.plan_dict(res, described)
    return {
        "exists": res.exists,
        "topology": {"kind": res.topology.kind, "long_links": list(res.topology.long_links)},
        "path": None if res.path is None else problem.angle_out(res.path),
        "moves": [{"kind": m.kind, "start": m.start, "end": m.end, "links": list(m.links)} for m in res.moves],
        "reason": res.reason,
        "stats": dict(res.stats, strategy=res.strategy),
        **_among(problem, res),
        **problem.describe(res.path if described else None, res.clearance),
    }


def _among(problem: Problem, res: planner.PlanResult) -> dict:
    """A plan's answer among obstacles: `certificate`, `clearance` and `searched`, where they apply."""
    if problem.obstacles is None:
        return {}
    return {"certificate": res.certificate, "clearance": problem.clearance_of(res.clearance), "searched": res.searched}


def refine_answer(req: RefineRequest, time_limit_s: float, max_samples: int | None = None,
                  described: bool = True) -> tuple[AnyProblem, dict]:
    """/v1/refine's answer as a dict (planning first, within `max_samples`, without a path);
    `described` as for `plan_answer`."""
    options = _refine_options(req, time_limit_s)
    resolved = resolve(req)
    if isinstance(resolved, LinkageProblem):
        return resolved, _refine_linkage(resolved, req, time_limit_s, max_samples, described)
    problem = resolved
    limits = problem.refine_limits(None if req.limits is None else req.limits.model_dump())
    keep: dict[str, Any] = {"joint_limits": list(problem.mechanism.joint_limits),
                            "joint_names": list(problem.mechanism.joint_names),
                            "obstacles": problem.planner_obstacles, "inertia": problem.inertia,
                            "actuated": problem.actuated}
    if req.path is not None:
        out = refine.refine(problem.lengths, problem.angle_in(req.path), options=options, limits=limits,
                            start=None if req.start is None else problem.start,
                            goal=problem.goal if isinstance(problem.goal, np.ndarray) else None, **keep)
    else:
        if problem.start is None or req.goal is None:
            raise refine.PathError("give `path`, or both `start` and `goal` (the service plans first)")
        planned = _plan(problem, req, max_samples)
        if planned.path is None:
            return problem, {"status": "no_path", "path": None, "times": None, "velocities": None, "accelerations": None,
                             "metrics": {}, "message": planned.reason, **problem.describe(None)}
        out = refine.refine(problem.lengths, planned.path, options=options, limits=limits, start=planned.path[0],
                            goal=planned.path[-1], **keep)
    return problem, {"status": out.status.value, "path": problem.angle_out(out.path), "times": out.times,
                     "velocities": problem.angle_out(out.velocities), "accelerations": problem.angle_out(out.accelerations),
                     "metrics": out.metrics, "message": out.message,
                     **({} if problem.obstacles is None else {"clearance": problem.clearance_of(out.clearance)}),
                     **({} if problem.inertia is None else {"dynamics": problem.dynamics_of(out.dynamics, out.times, out.active)}),
                     **problem.describe(out.path if described else None, out.clearance)}


def _refine_linkage(problem: LinkageProblem, req: RefineRequest, time_limit_s: float, max_samples: int | None,
                    described: bool) -> dict:
    """/v1/refine's answer for a linkage: its plan (from `start`, or the drawing, to `goal`), or the
    given `path` checked and sampled (`LinkageProblem.given`), smoothed with two or more inputs and
    timed along the path itself (`refine.refine_linkage`)."""
    limits, torque = problem.refine_limits(None if req.limits is None else req.limits.model_dump())
    started = time.perf_counter()
    if req.path is not None:
        planned = problem.given(req.path, req.max_step, max_samples)
    elif req.goal is None:
        raise refine.PathError("give `path`, or `goal` (and `start`, or none for the drawing): the service plans first")
    else:
        planned = _plan(problem, req, max_samples)
    if planned.path is None:
        return problem.timed_dict(planned, {"status": "no_path", "times": None, "velocities": None, "accelerations": None,
                                            "metrics": {}, "message": planned.reason or ""}, described)
    if torque is not None and planned.dead_points:
        where = problem.point_words(planned.dead_points[0])
        raise planner.OptionError(f"`limits.torque`: the path passes a dead point of its input at {where}, where the input "
                                  "alone cannot drive the mechanism (no torque or force moves it there): time it "
                                  "without a torque limit, or plan a motion that stays on one branch", "limits.torque")
    out = refine.refine_linkage(problem.construction, planned, limits, time_limit_s - (time.perf_counter() - started),
                                problem.inertia, torque, req.knots, req.max_step, problem.obstacles, problem.inputs_words)
    fields: dict[str, Any] = {"path": out.path, "status": out.status.value, "times": out.times, "velocities": out.velocities,
              "accelerations": out.accelerations, "metrics": out.metrics, "message": out.message}
    if problem.inertia is not None:
        fields["dynamics"] = problem.dynamics_of(out.dynamics, out.times, out.active)
    if problem.obstacles is not None:
        fields["clearance"] = problem.clearance_of(out.clearance)
    return problem.timed_dict(planned, fields, described, out.points)


def _selected(problem: Problem, joints: str | None) -> list[int]:
    """The joints `?joints=A,B` names (all when absent), as indices."""
    if joints is None or not joints.strip():
        return list(range(problem.mechanism.n))
    return [problem.mechanism.joint(key.strip()) for key in joints.split(",")]


def render(kind: str, problem: AnyProblem, answer: dict, fmt: str, joints: str | None = None,
           joint: str | None = None, spool: str | None = None, value: str = "angle") -> Answer:
    """`answer` (of `plan_answer` or `refine_answer`, or the same parsed back from its JSON) in
    format `fmt`; without a path every format is the JSON answer. With `spool` (a file name), a
    CSV or npy answer of `spool.SPOOL_FROM` bytes or more is written there instead. `value`: a
    motor table's joint angle or, with dynamics, its motor's torque; the CSV and npy tables get
    `tau_<joint>` columns when `include` asks for "torques", and a JointTrajectory's `effort`
    the actuated joints' torques."""
    status = answer.get("status", "")
    if kind == "plan":
        _no_times(fmt)
    elif status == refine.Status.UNTIMED and (fmt in export.TIMED or fmt in ("csv", "npy")):
        raise planner.OptionError(f"this refinement is untimed ({answer.get('message', '')}), so `format={fmt}` would "
                                  "export unit-duration times as if they kept the limits: take `format=json`, or loosen "
                                  "the limits or raise `time_limit_s`", "query.format")
    if fmt == "json" or answer.get("path") is None:
        return Answer(export.json_bytes(answer), export.JSON, status)
    path = problem.angle_in(answer["path"])
    if fmt in ("csv", "npy"):
        if kind != "plan":
            param_name, param = "t", np.asarray(answer["times"])
        else:
            param_name = "s"
            param = problem.path_parameter(path) if isinstance(problem, LinkageProblem) else refine.arc_parameter(path)
        media = export.CSV if fmt == "csv" else export.NPY
        names = problem.column_names(param_name)
        shape = (path.shape[0], len(names))
        if spool and shape[0] * shape[1] * 8 >= SPOOL_FROM:
            blocks = _table_blocks(problem, param, path, shape[1])
            with contextlib.suppress(OSError):  # a full spool (a container's small /dev/shm): the pipe then
                size = export.npy_file(spool, shape, blocks) if fmt == "npy" else export.csv_file(spool, names, blocks)
                return Answer(b"", media, status, spool, size)
            remove(spool)
        table = problem.column_values(param, path)
        torques = _torque_columns(problem, answer)
        if torques is not None:
            names = names + [f"tau_{name}" for name in torques[0]]
            table = np.column_stack([table, torques[1]])
        body = export.csv_bytes(names, table) if fmt == "csv" else export.npy_bytes(table)
        return Answer(body, media, status)
    times = np.asarray(answer["times"], dtype=float)
    if isinstance(problem, LinkageProblem):
        return _linkage_timed(problem, answer, path, times, fmt, joints, joint, value, status)
    q = problem.angle_out(problem.mechanism.joint_angles(path))
    if fmt == "motor_csv":
        if joint is None:
            raise planner.OptionError("`format=motor_csv` exports one joint: give `joint=` (a name or an index)", "query.joint")
        j = problem.mechanism.joint(joint)
        if value == "torque":
            return Answer(export.motor_csv_bytes(times, _motor_torque(problem, answer, j)), export.CSV, status)
        return Answer(export.motor_csv_bytes(times, q[:, j]), export.CSV, status)
    cols = _selected(problem, joints)
    vel, acc = np.asarray(answer["velocities"], dtype=float), np.asarray(answer["accelerations"], dtype=float)
    names = [problem.mechanism.joint_names[i] for i in cols]
    effort = _efforts(problem, answer, cols)
    return Answer(export.json_bytes(export.joint_trajectory(names, times, q[:, cols], vel[:, cols], acc[:, cols], effort)),
                  export.JSON, status)


def _linkage_timed(problem: LinkageProblem, answer: dict, path: np.ndarray, times: np.ndarray, fmt: str,
                   joints: str | None, joint: str | None, value: str, status: str) -> Answer:
    """A linkage's timed export: a motor table of one of its joints (`joint=`), or a
    JointTrajectory of its inputs, revolute joints and sliders (`joints=` selects them)."""
    if fmt == "motor_csv" and joint is None:
        raise planner.OptionError("`format=motor_csv` exports one joint: give `joint=` (an input's or a joint's name)",
                                  "query.joint")
    names, weights, angles = problem.motion_joints(joint if fmt == "motor_csv" else joints)
    radians = [path, problem.angle_in(answer["velocities"]), problem.angle_in(answer["accelerations"])]
    q, vel, acc = (np.where(angles, (x @ weights) / problem.scale, x @ weights) for x in radians)
    found = _torques(answer)
    if fmt == "motor_csv":
        if value == "torque":
            if found is None or names[0] not in found[0]:
                raise planner.OptionError(f"`value=torque` needs the torque or force of input {names[0]!r}: give the "
                                          "mechanism `inertia` and `limits` (which time the motion), and name an input",
                                          "query.value")
            return Answer(export.motor_csv_bytes(times, found[1][:, found[0].index(names[0])]), export.CSV, status)
        return Answer(export.motor_csv_bytes(times, q[:, 0]), export.CSV, status)
    effort = None
    if found is not None:  # each input's torque or force; 0 for the joints without a motor
        effort = np.zeros((times.size, len(names)))
        for c, name in enumerate(names):
            if name in found[0]:
                effort[:, c] = found[1][:, found[0].index(name)]
    return Answer(export.json_bytes(export.joint_trajectory(names, times, q, vel, acc, effort)), export.JSON, status)


def _torques(answer: dict) -> tuple[list[str], np.ndarray] | None:
    """The answer's actuated joints and their torques `(K, a)` (NaN where singular), or None."""
    dynamics = answer.get("dynamics")
    if not dynamics:
        return None
    tau = np.array([[np.nan if x is None else x for x in row] for row in dynamics["torques"]], dtype=float) \
        if isinstance(dynamics["torques"], list) else np.asarray(dynamics["torques"], dtype=float)
    return list(dynamics["actuated"]), tau.reshape(-1, len(dynamics["actuated"]))


def _torque_columns(problem: AnyProblem, answer: dict) -> tuple[list[str], np.ndarray] | None:
    """The `tau_<joint>` columns when `include` asks for "torques" and the answer has them."""
    return _torques(answer) if "torques" in problem.include else None


def _motor_torque(problem: Problem, answer: dict, joint: int) -> np.ndarray:
    found = _torques(answer)
    name = problem.mechanism.joint_names[joint]
    if found is None or name not in found[0]:
        raise planner.OptionError(f"`value=torque` needs the torque of joint {name!r}: give the mechanism `inertia` and "
                                  "list the joint in `actuated` (and `limits`, which time the motion)", "query.value")
    return found[1][:, found[0].index(name)]


def _efforts(problem: Problem, answer: dict, cols: list[int]) -> np.ndarray | None:
    """A JointTrajectory's `effort` `(K, len(cols))`: each exported joint's motor torque, 0 for a
    joint without a motor; None without dynamics."""
    found = _torques(answer)
    if found is None:
        return None
    names = [problem.mechanism.joint_names[i] for i in cols]
    out = np.zeros((found[1].shape[0], len(cols)))
    for c, name in enumerate(names):
        if name in found[0]:
            out[:, c] = found[1][:, found[0].index(name)]
    return out


def _table_blocks(problem: AnyProblem, param: np.ndarray, path: np.ndarray, width: int) -> Iterator[np.ndarray]:
    """`problem.column_values(param, path)` in consecutive row blocks (about `TABLE_BLOCK`
    numbers each). Each block is computed with the path's first row in front, which sets the
    joint angles' 2 pi branch as for the whole path, and then dropped."""
    step = max(1, TABLE_BLOCK // width)
    for lo in range(0, path.shape[0], step):
        hi = min(path.shape[0], lo + step)
        rows = np.concatenate([path[:1], path[lo:hi]])
        yield problem.column_values(np.concatenate([param[:1], param[lo:hi]]), rows)[1:]


def plan_job(req: PlanRequest, fmt: str, max_samples: int | None = None, spool: str | None = None) -> Answer:
    """The answer of /v1/plan; past `max_samples` samples a `WorkLimitError` (413)."""
    _no_times(fmt)
    problem, answer = plan_answer(req, max_samples, described=fmt == "json")
    return render("plan", problem, answer, fmt, spool=spool)


def refine_job(req: RefineRequest, fmt: str, time_limit_s: float, max_samples: int | None = None,
               joints: str | None = None, joint: str | None = None, spool: str | None = None, value: str = "angle") -> Answer:
    """The answer of /v1/refine (planning first, within `max_samples`, without a path)."""
    problem, answer = refine_answer(req, time_limit_s, max_samples, described=fmt == "json")
    return render("refine", problem, answer, fmt, joints, joint, spool, value)


def plot_job(req: PlotRequest, image: str, max_samples: int | None = None, time_limit_s: float | None = None) -> Answer:
    """The planned motion drawn (`planner.drawing.problem_figure`), refined first if asked
    (within `time_limit_s`, the caps' bound)."""
    problem = _single_loop(resolve(req), "a plot")
    res = _plan(problem, req, max_samples)
    refined = None
    if res.path is not None and req.refine:
        limit: dict[str, Any] = {} if time_limit_s is None else {"time_limit_s": time_limit_s}
        refined = refine.refine(problem.lengths, res.path, options=refine.RefineOptions(max_step=req.max_step, **limit),
                                obstacles=problem.planner_obstacles)
    goal = res.path[-1] if res.path is not None else problem.goal if isinstance(problem.goal, np.ndarray) else None
    fig = drawing.problem_figure(problem.mechanism.linkage, problem.start, goal, res,
                                 None if refined is None else refined.path,
                                 "" if refined is None else refined.status.value, problem.planner_obstacles)
    return Answer(drawing.figure_bytes(fig, image), export.IMAGES[image])


#: endpoint -> its request model
MODELS: dict[str, type[BaseModel]] = {"topology": TopologyRequest, "plan": PlanRequest, "refine": RefineRequest,
                                      "plot": PlotRequest}


def answer_of(kind: str, body: BaseModel | bytes, caps: Caps) -> dict:
    """The JSON answer of endpoint `kind` (plan, refine or topology) for `body` (a validated
    request or its raw bytes) as a dict, arrays as numpy: what a job stores
    (`service.jobqueue.packing`); `export.json_bytes` of it is the endpoint's JSON answer."""
    return _answer(*_admitted(kind, body, caps))


def _admitted(kind: str, body: BaseModel | bytes, caps: Caps) -> tuple[BaseModel, dict]:
    """`body` validated (unless it is a request already) and within the caps, with its bounds."""
    req = body if isinstance(body, BaseModel) else validate(MODELS[kind], body)
    return req, caps.admit(req)


T = TypeVar("T")


def _each(fn: Callable[[Any], T], values: list[Any]) -> list[T | Exception]:
    """`fn` of each value, an exception (a value's own, or what `fn` raised) in its place."""
    out: list[T | Exception] = []
    for value in values:
        if isinstance(value, Exception):
            out.append(value)
            continue
        try:
            out.append(fn(value))
        except Exception as exc:  # noqa: BLE001 - the item's own error, answered in its place
            out.append(exc)
    return out


def answers_of(kind: str, bodies: list[bytes | Exception], caps: Caps) -> list[dict | Exception]:
    """`answer_of` of each of `bodies` (a batch's items; an exception stands for an item already
    refused), each item's exception in its place. Plans go stage by stage across the items
    (validate and admit every item, then resolve, plan, describe), with the same answers as one
    by one: each stage's code and data stay warm, which saves a tenth of a six-bar item's time
    (`python -m bench.jobs`)."""
    admitted = _each(lambda body: _admitted(kind, body, caps), bodies)
    if kind != "plan":
        return _each(lambda item: _answer(*item), admitted)
    resolved = _each(lambda item: (item, resolve(item[0])), admitted)
    planned = _each(lambda item: (item[1], _plan(item[1], item[0][0], item[0][1]["max_samples"])), resolved)
    return _each(lambda item: _plan_dict(*item), planned)


def _answer(req: BaseModel, bounds: dict) -> dict:
    """`answer_of` of an admitted request."""
    if isinstance(req, TopologyRequest):
        return topology_answer(req)
    if isinstance(req, RefineRequest):
        return refine_answer(req, bounds["time_limit_s"], bounds["max_samples"])[1]
    if not isinstance(req, PlanRequest) or isinstance(req, PlotRequest):
        raise TypeError(f"no JSON answer for {type(req).__name__}")
    return plan_answer(req, bounds["max_samples"])[1]


def request_job(kind: str, body: BaseModel | bytes, fmt: str, caps: Caps, joints: str | None = None,
                joint: str | None = None, spool: str | None = None, value: str = "angle") -> Answer:
    """The answer of endpoint `kind` for `body`: a validated request, or the raw bytes of a large
    one (validated here, in the worker, so the main process never parses it); the caps are
    applied either way. `joints` and `joint` select the joints of a refinement's timed exports;
    a large CSV or npy answer is written to the file `spool` when given."""
    req = body if isinstance(body, BaseModel) else validate(MODELS[kind], body)
    bounds = caps.admit(req)
    if isinstance(req, TopologyRequest):
        return Answer(export.json_bytes(topology_answer(req)), export.JSON)
    if isinstance(req, RefineRequest):
        return refine_job(req, fmt, bounds["time_limit_s"], bounds["max_samples"], joints, joint, spool, value)
    if isinstance(req, PlotRequest):
        return plot_job(req, fmt, bounds["max_samples"], bounds.get("time_limit_s"))
    assert isinstance(req, PlanRequest), type(req)
    return plan_job(req, fmt, bounds["max_samples"], spool)
