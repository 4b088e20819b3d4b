"""The designer's description of a linkage: pivots, named joints, joint limits, coupler points,
and goals given by driven joints (`../shared/design/api.md`, "Mechanisms").

`Mechanism.from_pivots(pivots, ...)` is the value object the service and scripts share: the
lengths and the start configuration come from the pivots, joints have names, and the series a
designer reads (joint angles, pivot and coupler point positions, limit violations) are computed
from a path of link angles. Angles here are radians; units are the service's edge.

Conventions: link i runs from pivot i to pivot i+1 (mod n), link 0 is the fixed base; joint i
sits at pivot i, between link i-1 and link i, and its angle is `theta_i - theta_{i-1}` (joint 0:
`theta_0 - theta_{n-1}`), wrapped to (-pi, pi] at a path's first sample and continuous after.

A goal by driven joints (`Mechanism.drive`): the given joints take the given values, and the
others follow by continuation from the start (the driven joints move linearly to their targets,
every sample projected onto closure with them fixed, minimum-norm), so the result is the closed
configuration reached from the start in its own assembly, and the samples are the motion a
designer expects (for a four-bar driven by its crank: the crank monotonic, the rocker on its
branch). Whether any closed configuration has those joint values is decided exactly first:
fixed joints weld their links into rigid bodies, and the bodies' chords must form a closable
polygon. `assembly="other"` mirrors the bodies' polygon about the base body's chord (the other
assembly mode).
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.contract import DEFAULT_MAX_STEP, DEFAULT_STRATEGY, INPUT_CLOSURE_TOL, PATH_CLOSURE_TOL
from planner.errors import ConfigurationError, WorkLimitError
from planner.loop import Linkage, Move, MoveKind, PlanResult, check_path, wrap
from planner.loop.geometry import closure_residual
from planner.loop.sampling import fewest_samples
from planner.obstacles import DEFAULT_SEARCH_SECONDS, CollisionError, ObstacleError, Obstacles, certified, check_clearance, check_ends
from planner.planning import plan

from .errors import DriveError, MechanismError

__all__ = ["ASSEMBLIES", "MAX_VIOLATIONS", "CouplerPoint", "Mechanism", "wrap_joint"]

#: Which assembly a driven goal is solved in: the start's, or the mirror image of its bodies.
ASSEMBLIES = ("start", "other")
#: At most this many limit violations are listed.
MAX_VIOLATIONS = 10


def wrap_joint(angle: object) -> np.ndarray:
    """Angles wrapped to (-pi, pi] (the joint-angle convention at a path's first sample)."""
    a = np.asarray(angle, dtype=float)
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


@dataclass(frozen=True)
class CouplerPoint:
    """A point fixed to `link`: `p_link + along (p_{link+1} - p_link) + normal R90 (p_{link+1} - p_link)`."""

    name: str
    link: int
    along: float
    normal: float


#: joint names, joint limits (n entries `(lo, hi)` or None), coupler points (objects or dicts)
Names = Sequence[str] | None
Limits = Sequence[Sequence[float] | None] | None
Points = Iterable[CouplerPoint | Mapping[str, Any]]


def _rot(theta: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(theta), np.sin(theta)], axis=-1)


@dataclass(frozen=True)
class Mechanism:
    """A validated mechanism: `linkage`, `joint_names (n,)`, `joint_limits` (n entries `(lo, hi)`
    or None, radians), `coupler_points`, `origin (2,)` (pivot 0), and `start (n,)` the link
    angles of the pivots it was made from (None when made from lengths)."""

    linkage: Linkage
    joint_names: tuple[str, ...]
    joint_limits: tuple[tuple[float, float] | None, ...]
    coupler_points: tuple[CouplerPoint, ...] = ()
    origin: np.ndarray = field(default_factory=lambda: np.zeros(2))
    start: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.linkage.n

    @classmethod
    def from_pivots(cls, pivots: object, joint_names: Names = None, joint_limits: Limits = None,
                    coupler_points: Points = ()) -> Mechanism:
        """The mechanism whose pivots `(n, 2)` are given in loop order (its start configuration)."""
        try:
            p = np.asarray(pivots, dtype=float)
        except (TypeError, ValueError) as exc:
            raise MechanismError(f"`mechanism.pivots` must be a list of [x, y] points: {exc}", "mechanism.pivots") from None
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 3:
            raise MechanismError(f"expected `mechanism.pivots` of shape (n, 2) with n >= 3, got {p.shape}", "mechanism.pivots")
        if not np.all(np.isfinite(p)):
            raise MechanismError("`mechanism.pivots` must be finite", "mechanism.pivots")
        chords = np.roll(p, -1, axis=0) - p  # link i: pivot i -> pivot i+1
        lengths = np.hypot(chords[:, 0], chords[:, 1])
        scale = float(np.abs(p).max()) or 1.0
        short = np.flatnonzero(lengths <= 1e-12 * scale)
        if short.size:
            i = int(short[0])
            raise MechanismError(f"pivots {i} and {(i + 1) % len(p)} coincide: link {i} would have length 0",
                                 "mechanism.pivots")
        start = np.arctan2(chords[:, 1], chords[:, 0])
        start = start[0] + np.concatenate([[0.0], np.cumsum(wrap_joint(np.diff(start)))])  # continuous from the base
        mech = cls.from_lengths(lengths, joint_names, joint_limits, coupler_points, origin=p[0])
        return cls(mech.linkage, mech.joint_names, mech.joint_limits, mech.coupler_points, p[0].copy(), start)

    @classmethod
    def from_lengths(cls, lengths: object, joint_names: Names = None, joint_limits: Limits = None,
                     coupler_points: Points = (), origin: object = (0.0, 0.0)) -> Mechanism:
        """The mechanism of `lengths (n,)` (no start of its own)."""
        linkage = lengths if isinstance(lengths, Linkage) else Linkage(lengths)
        n = linkage.n
        names = tuple(f"J{i}" for i in range(n)) if joint_names is None else tuple(str(x) for x in joint_names)
        if len(names) != n:
            raise MechanismError(f"`mechanism.joint_names` has {len(names)} names for {n} joints", "mechanism.joint_names")
        if len(set(names)) != n:
            dup = next(x for x in names if names.count(x) > 1)
            raise MechanismError(f"`mechanism.joint_names` repeats {dup!r}: names must be distinct", "mechanism.joint_names")
        limits: list[tuple[float, float] | None] = [None] * n
        if joint_limits is not None:
            entries = list(joint_limits)
            if len(entries) != n:
                raise MechanismError(f"`mechanism.joint_limits` has {len(entries)} entries for {n} joints",
                                     "mechanism.joint_limits")
            for i, entry in enumerate(entries):
                if entry is None:
                    continue
                lo, hi = (float(x) for x in entry)
                if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                    raise MechanismError(f"`mechanism.joint_limits[{i}]` must be finite [lo, hi] with lo < hi, got "
                                         f"[{lo:g}, {hi:g}]", "mechanism.joint_limits")
                limits[i] = (lo, hi)
        points = []
        for k, cp in enumerate(coupler_points or ()):
            point = cp if isinstance(cp, CouplerPoint) else CouplerPoint(**cp)
            if not 0 <= point.link < n:
                raise MechanismError(f"`mechanism.coupler_points[{k}].link` is {point.link}: links are 0..{n - 1}",
                                     "mechanism.coupler_points")
            points.append(point)
        if len({cp.name for cp in points}) != len(points):
            raise MechanismError("`mechanism.coupler_points` names must be distinct", "mechanism.coupler_points")
        return cls(linkage, names, tuple(limits), tuple(points), np.asarray(origin, dtype=float).reshape(2))

    # --- joints -------------------------------------------------------------------------------

    def joint(self, key: object) -> int:
        """The index of joint `key` (a name, or an index 0..n-1)."""
        if isinstance(key, str) and key in self.joint_names:
            return self.joint_names.index(key)
        i = -1
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
            i = int(key)
        elif isinstance(key, str) and key.isdigit():
            i = int(key)
        if not 0 <= i < self.n:
            raise MechanismError(f"no joint {key!r}: joints are {', '.join(self.joint_names)} (or 0..{self.n - 1})", "joints")
        return i

    def joint_angles(self, path: object) -> np.ndarray:
        """Joint angles `(K, n)` of link angles `(K, n)` (or `(n,)` -> `(n,)`): wrapped to
        (-pi, pi] at the first sample, continuous after."""
        th = np.asarray(path, dtype=float)
        q = th - np.roll(th, 1, axis=-1)
        first = q if q.ndim == 1 else q[0]
        return q + (wrap_joint(first) - first)

    def link_angles(self, joint_angles: object, base: float = 0.0, name: str = "joint_angles",
                    closed: bool = True) -> np.ndarray:
        """The link angles `(n,)` with link 0 at `base` and these joint angles `(n,)`; with
        `closed`, a `ConfigurationError` unless they close (to `INPUT_CLOSURE_TOL`)."""
        q = np.asarray(joint_angles, dtype=float)
        if q.shape != (self.n,) or not np.all(np.isfinite(q)):
            raise ConfigurationError(f"expected `{name}` as {self.n} finite angles, got shape {q.shape}", name)
        theta = base + np.concatenate([[0.0], np.cumsum(q[1:])])
        return self.linkage.configuration(theta, name) if closed else theta

    def link_angles_of_pivots(self, pivots: object, name: str = "pivots") -> np.ndarray:
        """The link angles `(n,)` of pivot positions `(n, 2)`, which must give this mechanism's
        lengths (to 1e-6 relative)."""
        other = Mechanism.from_pivots(pivots)
        if other.n != self.n:
            raise ConfigurationError(f"`{name}` has {other.n} pivots for a mechanism of {self.n}", name)
        lengths = self.linkage.lengths
        err = float(np.abs(other.linkage.lengths - lengths).max() / lengths.max())
        if err > INPUT_CLOSURE_TOL:
            i = int(np.argmax(np.abs(other.linkage.lengths - lengths)))
            raise ConfigurationError(f"`{name}` gives link {i} the length {other.linkage.lengths[i]:.9g}, not "
                                     f"{lengths[i]:.9g} (relative difference {err:.1e} > 1e-6)", name)
        assert other.start is not None
        return other.start

    def configuration_of(self, form: object, name: str = "configuration", base: float | None = None,
                         scale: float = 1.0, closed: bool = True) -> np.ndarray:
        """The link angles `(n,)` (radians) of a configuration in any of the designer's forms:
        link angles (`n` numbers, or `{"link_angles": [...]}`), `{"joint_angles": [...]}` (link 0
        at `base`, default the start's base angle or 0) or `{"pivots": [[x, y], ...]}` (which must
        give this mechanism's lengths); angles in units of `scale` radians. With `closed` it must
        close to `INPUT_CLOSURE_TOL` (a `ConfigurationError` naming `name`)."""
        if isinstance(form, dict):
            if set(form) == {"pivots"}:
                return self.link_angles_of_pivots(form["pivots"], f"{name}.pivots")  # pivots always close
            if set(form) == {"joint_angles"}:
                first = (0.0 if self.start is None else float(self.start[0])) if base is None else base
                return self.link_angles(np.asarray(form["joint_angles"], dtype=float) * scale, first,
                                        f"{name}.joint_angles", closed)
            if set(form) != {"link_angles"}:
                raise ConfigurationError(f"`{name}` must be link angles, {{\"link_angles\"}}, {{\"joint_angles\"}} or "
                                         f"{{\"pivots\"}}, got keys {sorted(form)}", name)
            form = form["link_angles"]
        theta = np.asarray(form, dtype=float) * scale
        if theta.shape != (self.n,):
            raise ConfigurationError(f"expected `{name}` of shape ({self.n},), got {theta.shape}", name)
        return self.linkage.configuration(theta, name) if closed else theta

    def plan(self, start: object, goal: object, max_step: float = DEFAULT_MAX_STEP, strategy: str = DEFAULT_STRATEGY,
             max_samples: int | None = None, scale: float = 1.0, *, obstacles: Obstacles | None = None,
             search_seconds: float = DEFAULT_SEARCH_SECONDS, resolution: int | None = None,
             shown_in: float | None = None) -> PlanResult:
        """A plan from `start` (a form of `configuration_of`, or None: the pivots this mechanism
        was made from) to `goal`: a form, or driven joints `{"joints": {joint: angle, ...},
        "assembly": "start" | "other"}` (`plan_to_joints`); angles in units of `scale` radians.
        `obstacles` are in the pivots' frame (`planner.plan` plans among them; a driven motion
        that would hit one is replaced by a clear plan to its goal, or refused naming the
        contact, its angles in units of `shown_in` radians, default `scale`)."""
        among: dict[str, Any] | None = None if obstacles is None else {"obstacles": obstacles.moved(-self.origin),
                                                "search_seconds": search_seconds, "resolution": resolution}
        if start is None:
            if self.start is None:
                raise ConfigurationError("give `start`, or `mechanism.pivots` to start from", "start")
            theta = self.start
        else:  # closure is checked where it is planned from (`plan`, `plan_to_joints`)
            theta = self.configuration_of(start, "start", scale=scale, closed=False)
        if isinstance(goal, dict) and "joints" in goal:
            joints = {self.joint(key): float(v) * scale for key, v in goal["joints"].items()}
            return self.plan_to_joints(theta, joints, goal.get("assembly", "start"), max_step, strategy, max_samples,
                                       among, scale if shown_in is None else shown_in)
        target = self.configuration_of(goal, "goal", base=float(theta[0]), scale=scale, closed=False)
        return plan(self.linkage, theta, target, max_step=max_step, strategy=strategy, max_samples=max_samples,
                    **(among or {}))

    # --- series -------------------------------------------------------------------------------

    def pivots(self, path: object) -> np.ndarray:
        """Pivot positions `(K, n, 2)` of link angles `(K, n)` (pivot 0 at `origin`)."""
        th = np.atleast_2d(np.asarray(path, dtype=float))
        return self.origin + self.linkage.joint_positions(th)[:, :-1, :]

    def coupler(self, path: object) -> dict[str, np.ndarray]:
        """Each coupler point's positions `(K, 2)` along link angles `(K, n)`."""
        th = np.atleast_2d(np.asarray(path, dtype=float))
        if not self.coupler_points:
            return {}
        piv = self.pivots(th)
        out = {}
        for cp in self.coupler_points:
            base = piv[:, cp.link]
            chord = self.linkage.lengths[cp.link] * _rot(th[:, cp.link])
            normal = np.stack([-chord[:, 1], chord[:, 0]], axis=-1)
            out[cp.name] = base + cp.along * chord + cp.normal * normal
        return out

    def limit_violations(self, path: object, first: int = MAX_VIOLATIONS) -> list[dict]:
        """The first `first` samples of `path (K, n)` where a joint leaves its limits, ordered by
        sample: `{"joint" (name), "sample", "value", "limit"}` (radians)."""
        if all(lim is None for lim in self.joint_limits):
            return []
        q = np.atleast_2d(self.joint_angles(path))
        found = []
        for i, lim in enumerate(self.joint_limits):
            if lim is None:
                continue
            lo, hi = lim
            bad = np.flatnonzero((q[:, i] < lo - 1e-12) | (q[:, i] > hi + 1e-12))
            for k in bad[:first]:
                found.append({"joint": self.joint_names[i], "sample": int(k), "value": float(q[k, i]),
                              "limit": lo if q[k, i] < lo else hi})
        return sorted(found, key=lambda v: (v["sample"], v["joint"]))[:first]

    # --- driven joints ------------------------------------------------------------------------

    def bodies(self, fixed: set[int]) -> list[list[int]]:
        """The rigid bodies when the joints in `fixed` are fixed: lists of consecutive links
        (joint i welds link i-1 to link i), in loop order starting with the base's body."""
        n = self.n
        if len(fixed) == n:
            return [list(range(n))]
        # a body starts at every free joint
        starts = [i for i in range(n) if i not in fixed]
        bodies = []
        for a, b in zip(starts, starts[1:] + [starts[0] + n]):
            bodies.append([j % n for j in range(a, b)])
        k = next(i for i, body in enumerate(bodies) if 0 in body)
        return bodies[k:] + bodies[:k]

    def plan_to_joints(self, start: object, joints: dict[int, float], assembly: str = "start",
                       max_step: float = DEFAULT_MAX_STEP, strategy: str = DEFAULT_STRATEGY,
                       max_samples: int | None = None, among: dict[str, Any] | None = None,
                       scale: float = 1.0) -> PlanResult:
        """A plan from `start (n,)` to the goal where the joints of `joints` (index -> radians)
        take those values (`drive`): in start's assembly the continuation itself, checked against
        the path contract (one move of kind "driven"); in the other, `planner.plan` to the mirrored
        goal (which, with two components, may prove that no motion reaches it).

        `among`: `planner.plan`'s obstacle arguments (obstacles in the planner's frame). A driven
        motion that is not certified clear is replaced by the plan among them to its goal; when
        that finds no path, a `DriveError` names the driven joints' values where contact happens
        (in units of `scale` radians), the link and the obstacle."""
        theta = self.linkage.configuration(start, "start")
        samples = self.drive(theta, joints, assembly, max_step, max_samples)
        if assembly == "other":
            return plan(self.linkage.lengths, theta, samples[-1], max_step=max_step, strategy=strategy,
                        max_samples=max_samples, **(among or {}))
        began = time.perf_counter()
        path = check_path(self.linkage.lengths, samples, max_step, start=theta, goal=samples[-1])
        move = Move(MoveKind.DRIVEN, 0, path.shape[0] - 1, tuple(range(self.n)))
        driven = PlanResult(True, path, (move,), None, self.linkage.topology, "driven",
                            {"samples": int(path.shape[0]),
                             "samples_min": fewest_samples(path, [(0, path.shape[0] - 1)], max_step),
                             "segments": 1, "seconds": time.perf_counter() - began})
        if among is None:
            return driven
        obstacles = among["obstacles"]
        check_ends(self.linkage, obstacles, {"start": theta})
        try:
            return certified(driven, self.linkage, obstacles, max_step, max_samples)
        except CollisionError as contact:
            try:
                fallback = plan(self.linkage, theta, path[-1], max_step=max_step, strategy=strategy,
                                max_samples=max_samples, **among)
            except ObstacleError as exc:  # the driven goal itself collides
                why = str(exc)
            else:
                if fallback.exists:
                    return fallback
                why = str(fallback.reason)
            contact = _first_contact(self.linkage, path, obstacles, max_step, contact)
            unit = "rad" if scale == 1.0 else "deg"
            q = self.joint_angles(path[: contact.sample + 1])[-1]
            where = ", ".join(f"{self.joint_names[i]} = {q[i] / scale:.6g} {unit}" for i in sorted(joints))
            raise DriveError(f"driving joints {', '.join(self.joint_names[i] for i in sorted(joints))} hits obstacle "
                             f"{contact.obstacle!r} with link {contact.link} at {where} (sample {contact.sample}); no "
                             f"clear motion to that goal was found either: {why}", "goal.joints") from None

    def drive(self, start: np.ndarray, joints: dict[int, float], assembly: str = "start",
              max_step: float = DEFAULT_MAX_STEP, max_samples: int | None = None) -> np.ndarray:
        """Samples `(K, n)` from `start` to the closed configuration where each joint `i` of
        `joints` has angle `joints[i]` (radians): the joint moves from its start value (wrapped
        to (-pi, pi]) to that value as given, so 2 pi more or less turns it the other way round
        or once more; the others follow by continuation, in start's assembly or the mirrored one. Every
        sample closes to `PATH_CLOSURE_TOL` and moves each angle by at most `max_step`, so for
        `assembly="start"` the samples are a path; for "other" only the last is the goal.
        Raises `DriveError` naming the joints when no closed configuration has those values, and
        `WorkLimitError` when the joints' travel needs more than `max_samples` samples."""
        if assembly not in ASSEMBLIES:
            raise DriveError(f"`goal.assembly` must be one of {', '.join(ASSEMBLIES)}, got {assembly!r}", "goal.assembly")
        start = np.asarray(start, dtype=float)
        names = ", ".join(self.joint_names[i] for i in sorted(joints))
        fixed = sorted(joints)
        q0 = self.joint_angles(start)
        target = {i: float(joints[i]) for i in fixed}
        self._require_closable(start, target, names)
        travel = max((abs(target[i] - q0[i]) for i in fixed), default=0.0)
        if max_samples is not None and travel / max_step + 1 > max_samples:
            raise WorkLimitError(f"driving joints {names} by {travel:.6g} rad in steps of at most {max_step:g} needs more "
                                 f"than the {max_samples} samples allowed", "goal.joints", max_samples, int(travel / max_step) + 1)
        path = self._continue(start, target, max_step, names, max_samples)
        if assembly == "other":
            return np.vstack([start, self._mirror(path[-1], set(fixed))])
        return path

    def _require_closable(self, start: np.ndarray, target: dict[int, float], names: str) -> None:
        """Exact existence: with the driven joints at their targets, each body is rigid; its
        chord (first pivot to the end of its last link) must close with the others'."""
        q = self.joint_angles(start).copy()
        for i, v in target.items():
            q[i] = v
        chords = []
        for body in self.bodies(set(target)):
            rel = np.concatenate([[0.0], np.cumsum(q[body[1:]])])  # link angles within the body
            chords.append(float(np.hypot(*(self.linkage.lengths[body] @ _rot(rel)))))
        chords_arr = np.array(chords)
        total = float(self.linkage.lengths.sum())
        if len(chords) == 1:
            ok = chords[0] <= INPUT_CLOSURE_TOL * total
        elif len(chords) == 2:
            ok = abs(chords[0] - chords[1]) <= INPUT_CLOSURE_TOL * total
        else:
            ok = 2.0 * chords_arr.max() <= chords_arr.sum() + INPUT_CLOSURE_TOL * total
        if not ok:
            raise DriveError(f"no closed configuration has joints {names} at those values: fixed, they make rigid "
                             f"bodies with chords {', '.join(f'{c:.6g}' for c in chords)}, which cannot close a loop",
                             "goal.joints")

    def _constraints(self, theta: np.ndarray, fixed: list[int], values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals `(2 + f,)` (closure, then each fixed joint's error) and their Jacobian
        `(2 + f, n - 1)` in the non-base angles."""
        L = self.linkage.lengths
        c, s = np.cos(theta), np.sin(theta)
        q = theta - np.roll(theta, 1)
        res = np.concatenate([[L @ c, L @ s], wrap(q[fixed] - values)])  # errors modulo 2 pi
        jac = np.zeros((2 + len(fixed), self.n))
        jac[0], jac[1] = -L * s, L * c
        for r, i in enumerate(fixed):
            jac[2 + r, i] += 1.0
            jac[2 + r, (i - 1) % self.n] -= 1.0
        return res, jac[:, 1:]

    def _correct(self, theta: np.ndarray, fixed: list[int], values: np.ndarray) -> np.ndarray | None:
        """Minimum-norm Gauss-Newton onto closure with the fixed joints at `values` (base kept)."""
        th = theta.copy()
        total = float(self.linkage.lengths.sum())
        for _ in range(30):
            res, jac = self._constraints(th, fixed, values)
            if np.abs(res[:2]).max() <= 0.1 * PATH_CLOSURE_TOL * total and np.abs(res[2:]).max(initial=0.0) <= 1e-13:
                return th
            step, *_ = np.linalg.lstsq(jac, -res, rcond=1e-12)
            th[1:] += step
        return None

    def _continue(self, start: np.ndarray, target: dict[int, float], max_step: float, names: str,
                  max_samples: int | None) -> np.ndarray:
        fixed = sorted(target)
        q0 = self.joint_angles(start)
        begin, end = q0[fixed], np.array([target[i] for i in fixed])
        samples = [start]
        t, dt = 0.0, 1.0 if not fixed else min(1.0, 0.5 * max_step / max(float(np.abs(end - begin).max()), 1e-300))
        theta, prev_dt = start, dt
        while t < 1.0:
            nxt = min(1.0, t + dt)
            guess = theta + (theta - samples[-2]) * ((nxt - t) / prev_dt) if len(samples) > 1 else theta
            cand = self._correct(guess, fixed, begin + nxt * (end - begin))
            if cand is None or np.abs(cand - theta).max() > max_step:
                dt *= 0.5
                if dt < 1e-9:
                    raise DriveError(f"driving joints {names} from the start stops at a singular configuration "
                                     f"({100 * t:.3g} % of the way): the target is not reachable in start's assembly "
                                     "by moving them alone; give a goal configuration instead", "goal.joints")
                continue
            prev_dt = nxt - t
            theta, t = cand, nxt
            samples.append(theta)
            if max_samples is not None and len(samples) > max_samples:
                raise WorkLimitError(f"driving joints {names} needed more than the {max_samples} samples allowed "
                                     f"({100 * t:.3g} % of the way)", "goal.joints", max_samples, len(samples))
            dt = min(2.0 * dt, 1.0)
        path = np.array(samples)
        if closure_residual(self.linkage.lengths, path).max() > PATH_CLOSURE_TOL:  # pragma: no cover - _correct's check
            raise DriveError(f"driving joints {names}: a sample does not close", "goal.joints")
        return path

    def _mirror(self, theta: np.ndarray, fixed: set[int]) -> np.ndarray:
        """The other assembly of `theta`: its bodies' polygon mirrored about the base body's chord,
        each body kept rigid (its internal joint angles unchanged)."""
        bodies = self.bodies(fixed)
        L = self.linkage.lengths
        chords = np.array([L[b] @ _rot(theta[b]) for b in bodies])  # (B, 2)
        axis = chords[0] / np.hypot(*chords[0])
        out = theta.copy()
        for b, chord in zip(bodies[1:], chords[1:]):
            mirrored = 2.0 * (chord @ axis) * axis - chord
            turn = np.arctan2(mirrored[1], mirrored[0]) - np.arctan2(chord[1], chord[0])
            out[b] = theta[b] + wrap_joint(turn)
        out[bodies[0]] = theta[bodies[0]]
        return self.linkage.project(out)


def _first_contact(linkage: Linkage, path: np.ndarray, obstacles: Obstacles, max_step: float,
                   contact: CollisionError) -> CollisionError:
    """The first contact along `path`: `check_clearance` names the first sample that collides,
    which may come after a step it cannot certify, so the path up to the contact is checked
    again (up to the sample before it when that sample itself collides) until nothing earlier
    fails."""
    while contact.sample >= 1:
        s = contact.sample
        try:
            check_clearance(linkage, path[: s + 1], obstacles, max_step)
        except CollisionError as earlier:
            if earlier.sample < s:
                contact = earlier
                continue
            if s < 2:  # sample s collides, and before it there is one sample, the (clear) start
                break
            try:  # sample s itself collides: is there an earlier contact?
                check_clearance(linkage, path[:s], obstacles, max_step)
            except CollisionError as before:
                contact = before
                continue
        break
    return contact
