"""A request's problem when its mechanism is a linkage (api.md, "Linkages"): the linkage resolved
once (cached per description, with its construction and circuits, bounded in bytes), start and
goal in their forms, the plan along the circuits, the topology's circuits, and the answers as a
designer reads them (coordinates by name, angles in the request's units).

The service's `answers` module treats it like `planner.mechanism.Problem`: `plan`, `plan_dict`,
`topology`, `describe`, and the export's columns.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import orjson

from planner.cache import BytesLRU
from planner.contract import INPUT_CLOSURE_TOL
from planner.dynamics import motor_summary
from planner.errors import ConfigurationError, OptionError, PathError
from planner.obstacles import DEFAULT_SEARCH_SECONDS, Obstacles

from .circuits import Circuits, all_signs, circuits_of
from .clearance import LinkageClearance, check_linkage_clearance
from .construct import Construction
from .dynamics import LinkageDynamics, LinkageInertia
from .given import check_shape, given_plan
from .grid import drive_inputs, grid_plan
from .joints import limit_vector, motion_joints
from .model import JointLinkage
from .motion import Configuration, LinkagePlan, drive_one_input, plan_one_input
from .pylinkage_json import from_pylinkage
from .sampling import angle_columns, coordinate_names

__all__ = ["LINKAGE_CACHE_BYTES", "LinkageModel", "LinkageProblem", "model_of"]

#: Bytes of resolved linkages (their constructions and circuits) kept for requests that repeat them.
LINKAGE_CACHE_BYTES = 16 << 20
#: A configuration given by positions matches an assembly to this, relative to the drawing's size.
POSITIONS_RTOL = 1e-6


@dataclass(frozen=True, eq=False)
class LinkageModel:
    """A linkage resolved once: the value object, its construction and (one input) its circuits."""

    linkage: JointLinkage
    construction: Construction
    circuits: Circuits | None

    @property
    def nbytes(self) -> int:
        return 4096 + 64 * len(self.construction.points) * 8 + (0 if self.circuits is None else self.circuits.nbytes)


_models: BytesLRU[LinkageModel] = BytesLRU(LINKAGE_CACHE_BYTES)


def _description(mechanism: Mapping[str, Any]) -> tuple[dict, bool]:
    """The joints-and-links description, and whether it came from pylinkage (radians)."""
    if "pylinkage" in mechanism:
        return from_pylinkage(mechanism["pylinkage"]), True
    return dict(mechanism), False


def model_of(mechanism: Mapping[str, Any], scale: float = 1.0) -> LinkageModel:
    """The resolved linkage of a `mechanism` description (cached by its content and `scale`)."""
    key = orjson.dumps({"m": mechanism, "s": scale}, option=orjson.OPT_SORT_KEYS | orjson.OPT_SERIALIZE_NUMPY)

    def make() -> LinkageModel:
        d, radians = _description(mechanism)
        linkage = JointLinkage.of(d, 1.0 if radians else scale)
        construction = Construction(linkage)
        circuits = circuits_of(construction, 0) if len(linkage.inputs) == 1 else None
        return LinkageModel(linkage, construction, circuits)

    return _models.get(key, make, lambda m: m.nbytes + len(key))[0]


@dataclass(frozen=True)
class LinkageProblem:
    """A linkage request resolved: the `model`, `start` (a Configuration), `goal` (a Configuration,
    a driven target `{"input": index, "value": radians or length}`, or None), `units`, `include`,
    the mechanism's mass properties and loads (`inertia`, when it gives `inertia`), `obstacles`, and
    `start_given` (False: `start` is the drawing)."""

    model: LinkageModel
    start: Configuration
    goal: Configuration | dict | None
    units: str
    include: tuple[str, ...]
    inertia: LinkageInertia | None = None
    obstacles: Obstacles | None = None
    start_given: bool = False

    @classmethod
    def of(cls, description: Mapping[str, Any]) -> LinkageProblem:
        """The problem of a request's description whose `mechanism` gives `joints` (or `pylinkage`).
        Raises the planner's errors (422) for a bad description or form."""
        units = description.get("units", "rad")
        scale = np.pi / 180.0 if units == "deg" else 1.0
        for key in ("actuated", "lengths"):
            if description.get(key) is not None:
                raise OptionError(f"`{key}` does not apply to a linkage given by joints and links yet", key)
        mechanism = description["mechanism"]
        model = model_of(mechanism, scale)
        include = tuple(description.get("include") or ("link_angles",))
        inertia = None
        if isinstance(mechanism, Mapping) and mechanism.get("inertia") is not None:
            inertia = LinkageInertia.of(model.construction, mechanism["inertia"], mechanism.get("gravity"),
                                        mechanism.get("loads") or ())
        elif isinstance(mechanism, Mapping) and (mechanism.get("gravity") is not None or mechanism.get("loads")):
            raise OptionError("`mechanism.gravity` and `mechanism.loads` act on masses: give `mechanism.inertia` too",
                              "mechanism.inertia")
        shell = cls(model, Configuration(0.0, ()), None, units, include)
        start_form = description.get("start")
        start = shell.drawn if start_form is None else shell.configuration(start_form, "start")
        goal_form = description.get("goal")
        goal: Configuration | dict | None = None
        if isinstance(goal_form, Mapping) and "joints" in goal_form:
            given = dict(goal_form["joints"])
            names = [i.name for i in model.linkage.inputs]
            for name in given:
                shell._input_index(name, "goal.joints")
            if sorted(given) != sorted(names):
                raise ConfigurationError(f"a driven goal gives every input's value, `{{\"joints\": {{input: value}}}}`: the "
                                         f"inputs are {names}, got {sorted(given)}", "goal.joints")
            values = tuple(shell._value_in(i, float(given[n])) for i, n in enumerate(names))
            goal = {"input": 0, "value": values[0], "values": values}
        elif goal_form is not None:
            goal = shell.configuration(goal_form, "goal", start)
        obstacles = None
        if description.get("obstacles") is not None:
            obstacles = Obstacles.of(description["obstacles"], description.get("clearance", 0.0),
                                     description.get("link_width", 0.0))
        return cls(model, start, goal, units, include, inertia, obstacles, start_form is not None)

    # --- forms --------------------------------------------------------------------------------

    @property
    def linkage(self) -> JointLinkage:
        return self.model.linkage

    @property
    def construction(self) -> Construction:
        return self.model.construction

    @property
    def scale(self) -> float:
        return np.pi / 180.0 if self.units == "deg" else 1.0

    @property
    def drawn(self) -> Configuration:
        u = self.linkage.input_values(self.linkage.drawn[None])[0]
        return Configuration(float(u[0]), tuple(int(s) for s in self.construction.drawn_signs), tuple(map(float, u)))

    def _input_index(self, name: object, field: str) -> int:
        names = [i.name for i in self.linkage.inputs]
        if name not in names:
            raise ConfigurationError(f"`{field}` names input {name!r}; the inputs are {names}", field)
        return names.index(str(name))

    def _value_in(self, index: int, value: float) -> float:
        return value * self.scale if self.linkage.inputs[index].kind == "crank" else value

    def _value_out(self, index: int, value: float) -> float:
        return value / self.scale if self.linkage.inputs[index].kind == "crank" else value

    def configuration(self, form: object, name: str, base: Configuration | None = None) -> Configuration:
        """A configuration in a linkage's forms: `{"positions": {joint: [x, y]}}` (every moving
        joint, matched to 1e-6 of the size) or `{"inputs": {name: value}, "signs": "start" |
        {joint: +-1}}`."""
        if not isinstance(form, Mapping):
            raise ConfigurationError(f"`{name}` of a linkage is `{{\"positions\": ...}}` or `{{\"inputs\": ..., "
                                     f"\"signs\": ...}}`, got {type(form).__name__}", name)
        if "positions" in form:
            return self._from_positions(form["positions"], name)
        if "inputs" in form:
            return self._from_inputs(form["inputs"], form.get("signs", "start"), name, base)
        raise ConfigurationError(f"`{name}` must give `positions` or `inputs`, got keys {sorted(form)}", name)

    def _from_positions(self, given: Mapping[str, Any], name: str) -> Configuration:
        L, C = self.linkage, self.construction
        moving = [j.name for j in L.joints if not j.ground]
        missing = [m for m in moving if m not in given]
        unknown = [g for g in given if g not in L.names]
        if missing or unknown:
            raise ConfigurationError(f"`{name}.positions` must give every moving joint {moving}: missing {missing}, "
                                     f"unknown {unknown}", f"{name}.positions")
        X = L.drawn.copy()
        for k, j in enumerate(L.joints):
            if j.name in given:
                X[k] = np.asarray(given[j.name], dtype=float)
        values = L.input_values(X[None])[0]
        u = float(values[0])
        signs = all_signs(len(C.signed))
        P, _ = C.positions(np.broadcast_to(values, (signs.shape[0], values.size)), signs)
        err = np.abs(P[:, :len(L.joints)] - X[None]).max(axis=(1, 2))
        best = int(np.argmin(err))
        if not err[best] <= POSITIONS_RTOL * L.size:
            raise ConfigurationError(f"`{name}.positions` is no assembly of the linkage: at input {u:.9g} the nearest "
                                     f"assembly is {err[best]:.3g} away (more than {POSITIONS_RTOL:g} of its size): the "
                                     "drawing does not close", f"{name}.positions")
        return Configuration(u, tuple(int(s) for s in signs[best]), tuple(map(float, values)))

    def _from_inputs(self, values: Mapping[str, Any], signs: object, name: str, base: Configuration | None) -> Configuration:
        if len(values) != len(self.linkage.inputs) or any(k not in [i.name for i in self.linkage.inputs] for k in values):
            raise ConfigurationError(f"`{name}.inputs` must give every input {[i.name for i in self.linkage.inputs]}, got "
                                     f"{sorted(values)}", f"{name}.inputs")
        given = tuple(self._value_in(i, float(values[inp.name])) for i, inp in enumerate(self.linkage.inputs))
        u = given[0]
        ref = base if base is not None else self.drawn
        sg = list(ref.signs)
        if isinstance(signs, Mapping):
            by_joint = {s.joint: s.sign for s in self.construction.signed}
            for joint, v in signs.items():
                if joint not in by_joint or v not in (1, -1):
                    raise ConfigurationError(f"`{name}.signs` maps a joint a dyad places ({sorted(by_joint)}) to +1 or -1, "
                                             f"got {joint!r}: {v!r}", f"{name}.signs")
                sg[by_joint[joint]] = int(v)
        elif signs != "start":
            raise ConfigurationError(f"`{name}.signs` is \"start\" or a map joint -> +-1, got {signs!r}", f"{name}.signs")
        _, D = self.construction.positions(np.array([given]), np.array(sg, dtype=float))
        bad = np.flatnonzero(D[0] < 0)
        if bad.size:
            step = self.construction.signed[int(bad[0])]
            raise ConfigurationError(f"`{name}`: no assembly at input {values}: joint {step.joint!r}'s links "
                                     f"{list(step.links)} cannot close there", f"{name}.inputs")
        return Configuration(u, tuple(sg), given)

    # --- planning -----------------------------------------------------------------------------

    def _circuits(self) -> Circuits:
        if self.model.circuits is None:
            raise OptionError(f"planning a linkage with {len(self.linkage.inputs)} inputs (a certified grid over the "
                              "inputs) is not available yet: nbar plans linkages driven by one input", "mechanism.inputs")
        return self.model.circuits

    def plan(self, max_step: float, strategy: str = "fast", max_samples: int | None = None,
             search_seconds: float = DEFAULT_SEARCH_SECONDS, resolution: int | None = None) -> LinkagePlan:
        """The plan to the goal configuration, or the inputs driven to their targets: along the
        circuits with one input, over the certified grid with more (`resolution` cells per input,
        within `search_seconds`); among obstacles its clearance certified between samples too
        (a CollisionError, 422, names the first contact: planning around them is not done)."""
        res = self._plan(max_step, strategy, max_samples, search_seconds, resolution)
        if self.obstacles is None or res.path is None:
            return res
        assert res.signs is not None and res.points is not None
        a = len(self.linkage.inputs)
        cleared = check_linkage_clearance(self.construction, res.path[:, :a], res.signs, res.points, self.obstacles,
                                          self.inputs_words)
        return replace(res, clearance=cleared)

    def given(self, path: object, max_step: float, max_samples: int | None = None) -> LinkagePlan:
        """A path given by the user (`(K, c)` coordinates in the request's units) checked and taken
        as a plan (`given.given_plan`), its ends the start and goal when those are given too;
        among obstacles its clearance certified between samples."""
        try:
            arr = np.asarray(path, dtype=float)
        except (TypeError, ValueError):
            raise PathError("`path` must be rows of numbers, one per sample", "path") from None
        check_shape(self.construction, arr)
        circuits = self._circuits() if len(self.linkage.inputs) == 1 else None
        res = given_plan(self.construction, circuits, self.angle_in(arr), max_step, max_samples, self.step_words)
        assert res.path is not None and res.signs is not None and res.points is not None
        for name, conf, k in (("start", self.start if self.start_given else None, 0), ("goal", self.goal, -1)):
            if isinstance(conf, Configuration):
                a = len(self.linkage.inputs)
                apart = np.abs(np.asarray(conf.values) - res.path[k, :a]) / np.where(
                    [i.kind == "crank" for i in self.linkage.inputs], 1.0, self.construction.longest)
                if apart.max() > INPUT_CLOSURE_TOL or tuple(int(v) for v in res.signs[k]) != conf.signs:
                    raise PathError(f"`path` {'starts' if k == 0 else 'ends'} away from the `{name}` configuration given "
                                    "with it: give one or the other, or a path between them", "path")
        if self.obstacles is None:
            return res
        a = len(self.linkage.inputs)
        cleared = check_linkage_clearance(self.construction, res.path[:, :a], res.signs, res.points, self.obstacles,
                                          self.inputs_words)
        return replace(res, clearance=cleared)

    def inputs_words(self, u: np.ndarray) -> str:
        """Input values `(a,)` in words, in the request's units."""
        return ", ".join(f"{inp.name} = {self._value_out(i, float(v)):.6g}" for i, (inp, v) in
                         enumerate(zip(self.linkage.inputs, u, strict=True)))

    def clearance_of(self, cleared: LinkageClearance | None) -> dict | None:
        """An answer's `clearance` (`{"min", "sample", "link", "obstacle"}`), among obstacles."""
        if cleared is None or self.obstacles is None or not len(self.obstacles):
            return None
        return {"min": cleared.min, "sample": cleared.sample, "link": cleared.link, "obstacle": cleared.obstacle}

    def _plan(self, max_step: float, strategy: str, max_samples: int | None, search_seconds: float,
              resolution: int | None) -> LinkagePlan:
        if self.goal is None:
            raise ConfigurationError("give `goal`", "goal")
        if len(self.linkage.inputs) > 1:
            if isinstance(self.goal, dict):
                return drive_inputs(self.construction, self.start, self.goal["values"], max_step, max_samples, self.step_words)
            return grid_plan(self.construction, self.start, self.goal, max_step, max_samples, resolution, search_seconds)
        circuits = self._circuits()
        if isinstance(self.goal, dict):
            return drive_one_input(self.construction, circuits, self.start, self.goal["value"], max_step, max_samples,
                                   self.root_words)
        return plan_one_input(self.construction, circuits, self.start, self.goal, max_step, max_samples)

    def root_words(self, index: int) -> str:
        """A dead or change point in words: the input's value, the joint and the links in line."""
        d = self.root_dict(index)
        unit = " deg" if self.units == "deg" and self.linkage.inputs[0].kind == "crank" else ""
        return f"{d['input']} = {d['value']:.9g}{unit} (joint {d['joint']!r}: links {d['links']} in line)"

    def step_words(self, k: int) -> str:
        """A two-solution step in words: the joint it places and its links."""
        step = self.construction.signed[k]
        return f"joint {step.joint!r} (links {list(step.links)})"

    def root_dict(self, index: int) -> dict:
        """A dead or change point: `{"input", "value", "joint", "links"}` (value in units)."""
        circuits = self._circuits()
        root = circuits.roots[index]
        steps = [root.step] if root.kind == "dead" else list(root.steps)
        signed = [self.construction.signed[k] for k in steps if k >= 0]
        value = _canonical(circuits, root.value)
        return {"input": self.linkage.inputs[0].name, "value": self._value_out(0, value),
                "joint": signed[0].joint if signed else None,
                "links": [lk for s in signed for lk in s.links]}

    # --- answers ------------------------------------------------------------------------------

    @property
    def coordinates(self) -> list[str]:
        return coordinate_names(self.construction)

    def angle_out(self, path: np.ndarray) -> np.ndarray:
        """A path's coordinates `(K, c)` with its angle columns in the request's units."""
        return np.where(angle_columns(self.construction), path / self.scale, path)

    def angle_in(self, path: object) -> np.ndarray:
        """A path's coordinates `(K, c)` with its angle columns in radians."""
        arr = np.asarray(path, dtype=float)
        return np.where(angle_columns(self.construction), arr * self.scale, arr)

    def describe(self, path: np.ndarray | None = None) -> dict:
        return {"joint_names": self.linkage.names, "units": self.units, "coordinates": self.coordinates}

    def plan_dict(self, res: LinkagePlan, described: bool = True) -> dict:
        """/v1/plan's answer of `res` (arrays as numpy, angles in units)."""
        out: dict = {"exists": res.exists, "reason": res.reason, "stats": dict(res.stats),
                     "path": None if res.path is None else self.angle_out(res.path), "circuit": res.circuit,
                     "dead_points": [self._point_dict(p) for p in res.dead_points],
                     "change_points": [self._point_dict(p) for p in res.change_points],
                     **self.describe()}
        if "searched" in res.stats:
            out["searched"] = out["stats"].pop("searched")
        if self.obstacles is not None:
            out["clearance"] = self.clearance_of(res.clearance)
        if res.exists is False:
            circuits = self._circuits()
            out["certificate"] = {"kind": "circuits", "start": res.circuit["start"], "goal": res.circuit["goal"],
                                  "ranges": {"start": self._ranges(circuits, res.circuit["start"]),
                                             "goal": self._ranges(circuits, res.circuit["goal"])}}
        if described and res.points is not None and "positions" in self.include:
            out["positions"] = res.points[:, :len(self.linkage.joints)]
        if described and res.points is not None and "coupler_points" in self.include:
            out["coupler_points"] = self.coupler(res.points)
        return out

    def coupler(self, points: np.ndarray) -> dict[str, np.ndarray]:
        """Each coupler point's positions `(K, 2)` at points `(K, P, 2)`: `along` and `normal`
        fractions of the vector from its link's first joint to its second (its angle's points)."""
        out = {}
        for cp in self.linkage.coupler_points:
            a, b = self.construction.angle_points(cp.link)
            v = points[:, b] - points[:, a]
            out[cp.name] = points[:, a] + cp.along * v + cp.normal * np.stack([-v[:, 1], v[:, 0]], axis=1)
        return out

    def point_words(self, p: dict) -> str:
        """A dead or change point a path passes, in words (`root_words` with one input)."""
        if "root" in p:
            return self.root_words(p["root"])
        d = self._point_dict(p)
        return f"inputs {d['inputs']} (joint {d['joint']!r}: links {d['links']} in line)"

    def _point_dict(self, p: dict) -> dict:
        """A dead or change point a path passes, as the answer gives it (values in units)."""
        if "root" in p:
            return dict(self.root_dict(p["root"]), sample=p["sample"])
        names = [i.name for i in self.linkage.inputs]
        values = {n: float(self._value_out(i, v)) for i, (n, v) in enumerate(zip(names, p["values"]))}
        return {"input": names[0], "value": values[names[0]], "inputs": values, "joint": p["joint"], "links": p["links"],
                "sample": p["sample"]}

    def _ranges(self, circuits: Circuits, circuit: int) -> list[list[float]]:
        """The input's values on a circuit, as merged intervals within its range (in units)."""
        spans = []
        for arc in circuits.arcs_of(circuit):
            if arc.full_turn:
                spans.append((-np.pi, np.pi))
                continue
            lo = _canonical(circuits, arc.lo)
            hi = lo + (arc.hi - arc.lo)
            if circuits.periodic and hi > np.pi:
                spans += [(lo, np.pi), (-np.pi, hi - 2 * np.pi)]
            else:
                spans.append((lo, hi))
        spans.sort()
        merged: list[list[float]] = []
        for lo, hi in spans:
            if merged and lo <= merged[-1][1] + 1e-12:
                merged[-1][1] = max(merged[-1][1], hi)
            else:
                merged.append([lo, hi])
        return [[self._value_out(0, lo), self._value_out(0, hi)] for lo, hi in merged]

    def topology(self, forms: Sequence[object]) -> dict:
        """/v1/topology's answer: mobility, the circuits (whether the input turns fully, its ranges,
        dead points, branches), change points, the certificate, and a report per configuration.
        With two or more inputs there are no circuits of one input: the configurations are checked,
        and plans search the certified grid."""
        if len(self.linkage.inputs) > 1:
            return self._grid_topology(forms)
        circuits = self._circuits()
        name = self.linkage.inputs[0].name
        joint_of = {s.sign: s.joint for s in self.construction.signed}
        drawn = self.drawn
        drawn_arc = circuits.locate(drawn.u, np.array(drawn.signs))
        out = []
        for c in range(circuits.count):
            arcs = circuits.arcs_of(c)
            dead = sorted({e.root for a in arcs for e in (a.ends or ()) if e.kind == "dead"})
            out.append({"id": c, "drawn": drawn_arc is not None and drawn_arc.circuit == c,
                        "full_turn": {name: any(a.full_turn for a in arcs)},
                        "ranges": {name: self._ranges(circuits, c)},
                        "dead_points": [self.root_dict(r) for r in dead],
                        "branches": [{"id": a.id, "signs": {joint_of[k]: s for k, s in enumerate(a.signs)},
                                      "range": [self._value_out(0, _canonical(circuits, a.lo)),
                                                self._value_out(0, _canonical(circuits, a.lo) + a.hi - a.lo)],
                                      "ends": None if a.ends is None else [e.kind for e in a.ends]} for a in arcs]})
        reports = []
        for k, form in enumerate(forms):
            try:
                conf = self.configuration(form, f"configurations[{k}]")
            except ConfigurationError as exc:
                reports.append({"valid": False, "reason": str(exc), "circuit": None, "branch": None})
                continue
            arc = circuits.locate(conf.u, np.array(conf.signs))
            reports.append({"valid": arc is not None, "reason": None, "circuit": None if arc is None else arc.circuit,
                            "branch": None if arc is None else arc.id})
        changes = [self.root_dict(i) for i, r in enumerate(circuits.roots) if r.kind == "change"]
        return {"mobility": self.linkage.mobility, "inputs": [name], "circuits": out, "change_points": changes,
                "certificate": {"kind": "interval", "pieces": circuits.pieces,
                                "resolution": self._value_out(0, (circuits.hi - circuits.lo) * 1e-9)},
                "configurations": reports, **self.describe()}

    def _grid_topology(self, forms: Sequence[object]) -> dict:
        reports: list[dict] = []
        for k, form in enumerate(forms):
            try:
                self.configuration(form, f"configurations[{k}]")
                reports.append({"valid": True, "reason": None, "circuit": None, "branch": None})
            except ConfigurationError as exc:
                reports.append({"valid": False, "reason": str(exc), "circuit": None, "branch": None})
        return {"mobility": self.linkage.mobility, "inputs": [i.name for i in self.linkage.inputs], "circuits": [],
                "change_points": [], "certificate": {"kind": "grid", "note": "circuits are certified for one input; with "
                                                     "more, a plan searches a grid of certified cells over the inputs"},
                "configurations": reports, **self.describe()}

    # --- timing -------------------------------------------------------------------------------

    def refine_limits(self, limits: Mapping[str, Any] | None) -> tuple[tuple[np.ndarray, np.ndarray] | None,
                                                                       np.ndarray | None]:
        """The velocity and acceleration limits `(c,)` per coordinate (radians, the drawing's
        lengths) of a request's `limits` (`joints.limit_vector`), or None without limits; and the
        inputs' torque or force limits `(a,)` (a number for every input, one per input, or a map
        by input name, others unlimited; unscaled), or None."""
        if limits is None:
            return None, None
        motion = (limit_vector(self.construction, limits["velocity"], "limits.velocity", self.scale),
                  limit_vector(self.construction, limits["acceleration"], "limits.acceleration", self.scale))
        value = limits.get("torque")
        if value is None:
            return motion, None
        if self.inertia is None:
            raise OptionError("`limits.torque` limits the inputs' torques or forces, which need the mechanism's "
                              "`inertia`", "limits.torque")
        names = [i.name for i in self.linkage.inputs]
        if isinstance(value, Mapping):
            torque = np.full(len(names), np.inf)
            for key, v in value.items():
                if key not in names:
                    raise OptionError(f"`limits.torque` limits {key!r}, which is not an input (the inputs are {names})",
                                      "limits.torque")
                torque[names.index(key)] = float(v)
        elif isinstance(value, (list, tuple)):
            if len(value) != len(names):
                raise OptionError(f"`limits.torque` gives {len(value)} limits for {len(names)} inputs {names}",
                                  "limits.torque")
            torque = np.asarray(value, dtype=float)
        else:
            torque = np.full(len(names), float(value))
        if np.any(~(torque > 0)):
            raise OptionError(f"`limits.torque` must be positive, got {value!r}", "limits.torque")
        return motion, torque

    def dynamics_of(self, dynamics: LinkageDynamics | None, times: np.ndarray, active: Sequence[dict]) -> dict | None:
        """A timed answer's `dynamics`, with the single loop's names (api.md, "Dynamics"): the
        inputs (`actuated`), their torques or forces and power `(K, a)` (NaN where singular), every
        pin's reaction `(K, R, 2)` with its `pins` (joint, link) when `include` asks, the singular
        samples, per input the peak and RMS and the peak power, and where each limit is active."""
        if dynamics is None:
            return None
        names = list(dynamics.inputs)
        coords = self.coordinates
        runs = [{"limit": r["limit"], "joint": names[r["column"]] if r["limit"] == "torque" else coords[r["column"]],
                 "first": r["first"], "last": r["last"]} for r in active]
        motors = [dict(m, joint=name) for m, name in
                  zip(motor_summary(dynamics.forces, dynamics.power, dynamics.singular, times), names, strict=True)]
        out = {"actuated": names, "torques": dynamics.forces, "power": dynamics.power,
               "singular": np.flatnonzero(dynamics.singular).tolist(), "least_norm": False, "motors": motors,
               "active": runs}
        if "reactions" in self.include:
            out["reactions"] = dynamics.reactions
            out["pins"] = [list(p) for p in dynamics.pins]
        return out

    def timed_dict(self, res: LinkagePlan, fields: Mapping[str, Any], described: bool = True,
                   points: np.ndarray | None = None) -> dict:
        """/v1/refine's answer: the plan's (`plan_dict`) with a refinement's `fields` (`status`,
        `path`, `times`, `velocities` and `accelerations` in radians, `metrics`, `message`) and
        its `points` `(K, P, 2)` (for `include`'s positions and coupler points), in units."""
        out = self.plan_dict(res, described)
        out.update(fields)
        for key in ("path", "velocities", "accelerations"):
            if fields.get(key) is not None:
                out[key] = self.angle_out(fields[key])
        if points is not None and described:
            if "positions" in self.include:
                out["positions"] = points[:, :len(self.linkage.joints)]
            if "coupler_points" in self.include:
                out["coupler_points"] = self.coupler(points)
        return out

    def motion_joints(self, selected: str | None = None) -> tuple[list[str], np.ndarray, np.ndarray]:
        """The joints of a timed export (`joints.motion_joints`), those `?joints=A,B` names when
        given: names, weights `(c, e)` from the coordinates, which are angles `(e,)`."""
        names, weights, angles = motion_joints(self.construction)
        if selected is None or not selected.strip():
            return names, weights, angles
        keys = [key.strip() for key in selected.split(",")]
        unknown = [key for key in keys if key not in names]
        if unknown:
            raise OptionError(f"`joints` names {unknown}, which this linkage's timed export does not carry: its joints "
                              f"are {names}", "query.joints")
        idx = [names.index(key) for key in keys]
        return keys, weights[:, idx], angles[idx]

    # --- exports ------------------------------------------------------------------------------

    def path_parameter(self, path: np.ndarray) -> np.ndarray:
        """`s` `(K,)`: the path's summed motion so far (angles in radians, lengths in longest links)."""
        scale = np.where(angle_columns(self.construction), 1.0, self.construction.longest)
        d = np.abs(np.diff(path, axis=0)) / scale
        return np.concatenate([[0.0], np.cumsum(d.sum(axis=1))])

    def column_names(self, param_name: str) -> list[str]:
        unit = "deg" if self.units == "deg" else "rad"
        angles = angle_columns(self.construction)
        return [param_name] + [f"{n} [{unit}]" if a else n for n, a in zip(self.coordinates, angles)]

    def column_values(self, param: np.ndarray, path: np.ndarray) -> np.ndarray:
        return np.column_stack([np.asarray(param, dtype=float)[:, None], self.angle_out(path)])


def _canonical(circuits: Circuits, u: float) -> float:
    """A crank's angle that turns freely in [-pi, pi); other inputs as they are."""
    return float((u + np.pi) % (2 * np.pi) - np.pi) if circuits.periodic else float(u)
