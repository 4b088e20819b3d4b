"""A request's problem, resolved once from its description (api.md, "Mechanisms"): `lengths` or a
`mechanism`, `units`, start and goal in any of their forms (link angles, joint angles, pivots,
driven joints), obstacles, mass properties and motors; then planned (`Problem.plan`), and an
answer's path described as a designer reads it: names, units, series, limits, report,
clearance, dynamics and the export tables.

`Problem.of(description)` takes the description as plain data (the HTTP body's fields, as
`model_dump(exclude_none=True)` gives them); `mechanism_of` picks the kind of mechanism by its
description's keys (the single loop's `pivots` now), which is where another kind slots in.
Everything inside is radians and link angles; `Problem.angle_in` / `angle_out` convert at this
edge only, so the planner and the refiner never see degrees.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.cache import BytesLRU
from planner.contract import INPUT_CLOSURE_TOL
from planner.dynamics import Dynamics, DynamicsError, Inertia, actuated_joints
from planner.errors import ConfigurationError, OptionError
from planner.loop import Certified, Linkage, PlanResult
from planner.obstacles import Obstacles, link_clearance, winding_numbers

from .errors import MechanismError
from .pivots import Mechanism
from .report import four_bar_report, singularity_distance

if TYPE_CHECKING:
    from planner.linkages.problem import LinkageProblem

__all__ = ["TIME_UNIT", "Problem", "is_linkage", "mechanism_of", "problem_of"]

#: Column units of the CSV headers.
TIME_UNIT = "s"
#: Bytes of the mechanisms made from plain `lengths` kept for requests that repeat them (a batch
#: sweeps one design): validating lengths and classifying them costs about 60 us a request.
LENGTHS_CACHE_BYTES = 4 << 20
_by_lengths: BytesLRU[Mechanism] = BytesLRU(LENGTHS_CACHE_BYTES)


@dataclass(frozen=True)
class Problem:
    """A request resolved by its mechanism: `mechanism`, `start` `(n,)` link angles in radians
    (None when absent), `goal` `(n,)` link angles or driven joints `{"joints": {index: radians},
    "assembly"}` (None when absent), as `Mechanism.plan` takes them, `units`, `include`,
    whether the request used the designer's description (`named`: names and units in CSV
    headers), and its `obstacles` (in the pivots' frame; None without)."""

    mechanism: Mechanism
    start: np.ndarray | None
    goal: np.ndarray | dict | None
    units: str
    include: tuple[str, ...]
    named: bool
    obstacles: Obstacles | None = None
    inertia: Inertia | None = None
    actuated: tuple[int, ...] | None = None

    @classmethod
    def of(cls, description: Mapping[str, Any]) -> Problem:
        """The problem of a request's description (plain data: `lengths` or `mechanism`, `units`,
        `include`, `obstacles`, `clearance`, `link_width`, `actuated`, `start`, `goal`). A goal
        by driven joints stays `{"joints": {index: radians}, "assembly"}` for `plan`. Raises the
        planner's errors (422) for a bad description or form."""
        return _resolve(description)

    def configuration(self, form: object, name: str, base: float | None = None, closed: bool = True) -> np.ndarray:
        """Link angles `(n,)` (radians) of a configuration in any of the designer's forms (in
        the request's units), resolved by the mechanism (`Mechanism.configuration_of`); `closed`
        requires closure."""
        return self.mechanism.configuration_of(form, name, base, self.scale, closed)

    def plan(self, max_step: float, strategy: str, max_samples: int | None, search_seconds: float,
             resolution: int | None) -> PlanResult:
        """The plan of this problem: to its goal configuration or by its driven joints, among its
        obstacles when it has them."""
        return self.mechanism.plan(self.start, self.goal, max_step, strategy, max_samples, obstacles=self.obstacles,
                                   search_seconds=search_seconds, resolution=resolution, shown_in=self.scale)

    def topology(self, forms: Sequence[object]) -> dict:
        """The C-space's structure (`kind`, `long_links`, `components`, `dimension`, `note`) and a
        report per configuration of `forms`: `valid`, `residual`, `component`, and among
        obstacles its winding number about each (by name) and its links' least distance to them
        less the margin (< 0: it collides)."""
        linkage = self.mechanism.linkage
        topo = linkage.topology
        obstacles = self.planner_obstacles
        reports = []
        for k, form in enumerate(forms):
            theta = self.configuration(form, f"configurations[{k}]", closed=False)
            residual = float(linkage.residual(theta))
            valid = residual <= INPUT_CLOSURE_TOL and topo.kind != "empty"
            reports.append({"valid": valid, "residual": residual, "component": int(linkage.components(theta)) if valid else 0})
            if obstacles is not None and valid:
                reports[-1].update(_among_report(linkage, theta, obstacles))
        return {"kind": topo.kind, "long_links": list(topo.long_links), "components": topo.components,
                "dimension": topo.dimension, "note": topo.note, "configurations": reports}

    def refine_limits(self, limits: Mapping[str, Any] | None) -> dict | None:
        """Velocity and acceleration limits for `refine` (radians): per-joint maps to `(n,)` arrays
        (joints left out unlimited), values scaled from the request's units; torque limits, when
        given, one per actuated joint (a map by joint, others unlimited), unscaled."""
        if limits is None:
            return None
        out: dict = {}
        for key in ("velocity", "acceleration"):
            value = limits[key]
            if isinstance(value, dict):
                arr = np.full(self.mechanism.n, np.inf)
                for joint, v in value.items():
                    arr[self.mechanism.joint(joint)] = v
                value = arr
            out[key] = self.angle_in(value)
        torque = limits.get("torque")
        if isinstance(torque, dict):
            actuated = list(self.actuated or ())
            arr = np.full(len(actuated), np.inf)
            for joint, v in torque.items():
                j = self.mechanism.joint(joint)
                if j not in actuated:
                    raise OptionError(f"`limits.torque` limits joint {joint!r}, which has no motor "
                                              "(`mechanism.actuated`)", "limits.torque")
                arr[actuated.index(j)] = v
            torque = arr
        if torque is not None:
            out["torque"] = torque
        return out

    def dynamics_of(self, dynamics: Dynamics | None, times: np.ndarray | None, active: tuple[dict, ...] = ()) -> dict | None:
        """A timed answer's `dynamics` (api.md, "Dynamics"): torques and power `(K, a)` (NaN at
        singular samples), pivot reactions `(K, n, 2)` when `include` asks, the singular samples,
        per motor the peak and RMS torque and the peak power, and where each limit is active."""
        if dynamics is None:
            return None
        names = self.mechanism.joint_names
        motors = [dict(m, joint=names[m["joint"]]) for m in dynamics.summary(times)]
        joints = dynamics.actuated.tolist()
        runs = [{"limit": r["limit"], "joint": names[joints[r["column"]] if r["limit"] == "torque" else r["column"]],
                 "first": r["first"], "last": r["last"]} for r in active]
        out = {"actuated": [names[j] for j in joints], "torques": dynamics.torques,
               "power": dynamics.power, "singular": np.flatnonzero(dynamics.singular).tolist(),
               "least_norm": dynamics.least_norm, "motors": motors, "active": runs}
        if "reactions" in self.include:
            out["reactions"] = dynamics.reactions
        return out

    @property
    def planner_obstacles(self) -> Obstacles | None:
        """The obstacles in the planner's frame (joint 0 at the origin)."""
        return None if self.obstacles is None else self.obstacles.moved(-self.mechanism.origin)

    def clearance_of(self, cleared: Certified | None) -> dict | None:
        """An answer's `clearance` (`{"min", "sample", "link", "obstacle"}`), with obstacles."""
        if cleared is None or self.obstacles is None or not len(self.obstacles):
            return None
        return {"min": cleared.min, "sample": cleared.sample, "link": cleared.link, "obstacle": cleared.obstacle}

    @property
    def driven_joints(self) -> tuple[int, ...]:
        """The joints a driven goal drives (none for a goal configuration)."""
        return tuple(sorted(self.goal["joints"])) if isinstance(self.goal, dict) else ()

    @property
    def lengths(self) -> np.ndarray:
        return self.mechanism.linkage.lengths

    @property
    def scale(self) -> float:
        """Radians per unit of the request's angles."""
        return np.pi / 180.0 if self.units == "deg" else 1.0

    def angle_in(self, value: object) -> np.ndarray:
        """`value` in radians (the array itself when the request's unit is radians: no copy)."""
        arr = np.asarray(value, dtype=float)
        return arr if self.scale == 1.0 else arr * self.scale

    def angle_out(self, value: object) -> np.ndarray:
        """`value` in the request's unit (the array itself when that is radians: no copy)."""
        arr = np.asarray(value, dtype=float)
        return arr if self.scale == 1.0 else arr / self.scale

    # --- the answer's parts -------------------------------------------------------------------

    def series(self, path: np.ndarray) -> dict:
        """The `include`d series of `path (K, n)` beside `path` itself (link angles, in units):
        joint_angles `(K, n)`, pivots `(K, n, 2)`, coupler_points name -> `(K, 2)`."""
        out: dict = {}
        if "joint_angles" in self.include:
            out["joint_angles"] = self.angle_out(self.mechanism.joint_angles(path))
        if "pivots" in self.include:
            out["pivots"] = self.mechanism.pivots(path)
        if "coupler_points" in self.include:
            out["coupler_points"] = self.mechanism.coupler(path)
        return out

    def limits(self, path: np.ndarray) -> dict:
        """`{"ok", "violations": [{"joint", "sample", "value", "limit"}]}` (values in units)."""
        found = self.mechanism.limit_violations(path)
        for v in found:
            v["value"], v["limit"] = float(self.angle_out(v["value"])), float(self.angle_out(v["limit"]))
        return {"ok": not found, "violations": found}

    def report(self, path: np.ndarray) -> dict:
        """The designer's report of `path`: the smallest distance from a singular configuration
        (0 singular .. 1) and, for a four-bar, the transmission angle's range (units) and the
        dead points, for the driven ground joint (0 or 1; joint 1 otherwise)."""
        out: dict = {"singularity_distance_min": float(singularity_distance(self.mechanism.linkage, path).min())}
        if self.mechanism.n == 4:
            ground = [j for j in sorted(self.driven_joints) if j in (0, 1)]
            four = four_bar_report(self.mechanism, path, ground[0] if ground else 1)
            for key in ("transmission_angle_min", "transmission_angle_max"):
                four[key] = float(self.angle_out(four[key]))
            for dead in four["dead_points"]:
                dead["transmission_angle"] = float(self.angle_out(dead["transmission_angle"]))
            out["four_bar"] = four
        return out

    def describe(self, path: np.ndarray | None, cleared: Certified | None = None) -> dict:
        """What every answer with a path carries besides it: names, units, series, limits, report
        (among obstacles with the path's certified clearance, `cleared`)."""
        out: dict = {"joint_names": list(self.mechanism.joint_names), "units": self.units}
        if path is not None:
            out.update(self.series(path))
            out["limits"] = self.limits(path)
            out["report"] = self.report(path)
            among = self.clearance_of(cleared)
            if among is not None:
                out["report"]["clearance_min"] = among["min"]
        return out

    def columns(self, param_name: str, param: np.ndarray, path: np.ndarray) -> tuple[list[str], np.ndarray]:
        """The CSV/npy table of `path (K, n)`: headers and `(K, c)` values. Columns: the parameter
        (`t` or `s`), then per `include` in this order: link angles `theta_i`, joint angles (by
        name), pivots `p{i}.x, p{i}.y`, coupler points `{name}.x, {name}.y`. Headers carry units
        when the request used the designer's description (else the plain `t,theta_0,...`)."""
        return self.column_names(param_name), self.column_values(param, path)

    def _link_angles_shown(self) -> bool:
        return "link_angles" in self.include or not self.named

    def column_names(self, param_name: str) -> list[str]:
        """The headers of `columns`."""
        unit = "deg" if self.units == "deg" else "rad"

        def head(name: str, u: str | None) -> str:
            return f"{name} [{u}]" if self.named and u else name

        names = [head(param_name, TIME_UNIT if param_name == "t" else None)]
        n = self.mechanism.n
        if self._link_angles_shown():
            names += [head(f"theta_{i}", unit) for i in range(n)]
        if "joint_angles" in self.include:
            names += [head(name, unit) for name in self.mechanism.joint_names]
        if "pivots" in self.include:
            names += [f"p{i}.{axis}" for i in range(n) for axis in "xy"]
        if "coupler_points" in self.include:
            for point in self.mechanism.coupler_points:
                names += [f"{point.name}.x", f"{point.name}.y"]
        return names

    def column_values(self, param: np.ndarray, path: np.ndarray) -> np.ndarray:
        """The values `(K, c)` of `columns`."""
        blocks = [np.asarray(param, dtype=float)[:, None]]
        if self._link_angles_shown():
            blocks.append(self.angle_out(path))
        for key, block in self.series(path).items():
            if key == "pivots":
                blocks.append(block.reshape(block.shape[0], -1))
            elif key == "coupler_points":
                blocks.extend(block.values())
            else:
                blocks.append(block)
        return np.column_stack(blocks)


def _among_report(linkage: Linkage, theta: np.ndarray, obstacles: Obstacles) -> dict:
    """A configuration among obstacles: its winding number about each (by name) and its links'
    least distance to them less the margin (< 0: it collides; None without obstacles)."""
    if not len(obstacles):
        return {"winding": {}, "clearance": None}
    dist, _ = link_clearance(linkage, theta, obstacles)
    winding = winding_numbers(linkage, theta, obstacles)
    return {"winding": dict(zip(obstacles.names, map(int, winding), strict=True)),
            "clearance": float(dist.min()) - obstacles.margin}


def problem_of(description: Mapping[str, Any]) -> Problem | LinkageProblem:
    """The problem of a request's description, by its mechanism's kind: a linkage given by `joints`
    (or `pylinkage`) is `planner.linkages.LinkageProblem`'s, anything else `Problem.of`'s."""
    if is_linkage(description):
        from planner.linkages.problem import LinkageProblem  # the linkages room imports this one's errors

        return LinkageProblem.of(description)
    return Problem.of(description)


def is_linkage(description: Mapping[str, Any]) -> bool:
    """Whether the description's mechanism is a linkage given by joints and links (or pylinkage's)."""
    m = description.get("mechanism")
    return isinstance(m, Mapping) and ("joints" in m or "pylinkage" in m)


def mechanism_of(description: Mapping[str, Any]) -> Mechanism:
    """The mechanism a description gives: plain `lengths`, or a `mechanism` of a kind named by its
    keys (`pivots`: the single loop, `Mechanism.from_pivots`), its joint limits in `units`."""
    scale = np.pi / 180.0 if description.get("units", "rad") == "deg" else 1.0
    m = description.get("mechanism")
    if m is None:
        key = tuple(description.get("lengths") or ())  # the model gives exactly one of lengths and mechanism
        return _by_lengths.get(key, lambda: Mechanism.from_lengths(key), lambda m: 3 * m.linkage.lengths.nbytes + 512)[0]
    if "pivots" not in m:
        raise MechanismError(f"`mechanism` must give `pivots`, got keys {sorted(m)}", "mechanism")
    given = m.get("joint_limits")
    limits = None if given is None else [None if x is None else [v * scale for v in x] for x in given]
    return Mechanism.from_pivots(m["pivots"], m.get("joint_names"), limits, m.get("coupler_points") or ())


def _dynamics(description: Mapping[str, Any], mech: Mechanism) -> tuple[Inertia | None, tuple[int, ...] | None]:
    """The mechanism's mass properties and loads (`planner.dynamics.Inertia`) and its actuated
    joints, or None for each it does not give."""
    m = description.get("mechanism")
    beside = description.get("actuated")
    if beside is not None and (m is None or m.get("actuated") is not None):
        raise DynamicsError("give the motors once: `actuated` with a `mechanism` that has no `mechanism.actuated`",
                            "actuated")
    given = beside if beside is not None else None if m is None else m.get("actuated")
    if m is None or (m.get("inertia") is None and given is None):
        return None, None
    inertia = None
    if m.get("inertia") is not None:
        links = list(m["inertia"])
        if len(links) == mech.n - 1:  # the base's entry left out: it is ignored anyway
            links = [None, *links]
        if len(links) != mech.n:
            raise DynamicsError(f"`mechanism.inertia` has {len(links)} entries for {mech.n} links (give one per link, "
                                f"the base's null or left out)", "mechanism.inertia")
        points = {cp.name: (cp.link, cp.along, cp.normal) for cp in mech.coupler_points}
        inertia = Inertia.of(links, m.get("gravity"), m.get("loads") or [], points)
    actuated = None
    if given is not None:
        named = [mech.joint(j) for j in given]
        field = "actuated" if beside is not None else "mechanism.actuated"
        actuated = tuple(actuated_joints(np.asarray(named, dtype=int), mech.n, field).tolist())
    return inertia, actuated


def _resolve(description: Mapping[str, Any]) -> Problem:
    """`Problem.of`."""
    mech = mechanism_of(description)
    units, include = description.get("units", "rad"), tuple(description.get("include") or ("link_angles",))
    named = description.get("mechanism") is not None or units != "rad" or list(include) != ["link_angles"]
    specs = description.get("obstacles")
    obstacles = None if specs is None else Obstacles.of(specs, description.get("clearance", 0.0),
                                                        description.get("link_width", 0.0))
    inertia, actuated = _dynamics(description, mech)
    problem = Problem(mech, mech.start, None, units, include, named, obstacles, inertia, actuated)
    start_form, goal_form = description.get("start"), description.get("goal")
    start = mech.start if start_form is None else problem.configuration(start_form, "start")
    if goal_form is not None and start is None:
        raise ConfigurationError("give `start`, or `mechanism.pivots` to start from", "start")
    goal: np.ndarray | dict | None = None
    if isinstance(goal_form, Mapping) and "joints" in goal_form:
        goal = {"joints": {mech.joint(key): float(v) * problem.scale for key, v in goal_form["joints"].items()},
                "assembly": goal_form.get("assembly", "start")}
    elif goal_form is not None:
        goal = problem.configuration(goal_form, "goal", float(start[0]))  # type: ignore[index]
    return Problem(mech, start, goal, units, include, named, obstacles, inertia, actuated)
