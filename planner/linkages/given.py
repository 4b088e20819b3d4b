"""A linkage's path given by its user (refine's `path`), checked and taken as a plan.

Each sample's assembly is the sign vector whose constructions at the sample's inputs give its
coordinates, to `INPUT_CLOSURE_TOL` (angles in radians, lengths in longest links); the sample is
then placed exactly by the constructions. Between two samples the motion is the straight step of
the inputs on one branch: with one input both samples lie on one certified arc and the step stays
within it; with two or more the step is certified inside (every discriminant above 0) by interval
arithmetic. The assembly changes only at a sample on a dead point of the step that flips (one
input), where its two assemblies coincide. The steps are then sampled within `max_step` like a
plan's legs. A `PathError` names the first sample at fault.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from planner.contract import INPUT_CLOSURE_TOL
from planner.errors import PathError

from .circuits import Arc, Circuits, all_signs
from .construct import Construction
from .grid import Lines
from .motion import LinkagePlan, junction
from .sampling import Leg, LegSampler, coordinate_names, coordinates, join, unit_scale

__all__ = ["check_shape", "given_plan"]

#: Relative to the input's range: a sample this close to a certified dead point is on it.
ON_DEAD_POINT_RTOL = 1e-9
#: Samples times assemblies placed in one evaluation (bounds the memory of a long path's check).
BLOCK_ROWS = 1 << 15


def _assemblies(construction: Construction, path: np.ndarray) -> np.ndarray:
    """Per sample and sign vector, how far the constructions' coordinates are from the given ones
    `(K, S)` (angles wrapped, in radians; lengths in longest links). Where a discriminant is below 0
    the constructions hold its step in line, which is near only a sample on its dead point."""
    a = len(construction.linkage.inputs)
    signs = all_signs(len(construction.signed))
    K, S = path.shape[0], signs.shape[0]
    scale = unit_scale(construction)
    out = np.empty((K, S))
    block = max(1, BLOCK_ROWS // S)
    for k0 in range(0, K, block):  # blocks of samples: the evaluation's arrays stay small
        part = path[k0:k0 + block]
        U = np.repeat(part[:, :a], S, axis=0)
        X, _ = construction.positions(U, np.tile(signs, (part.shape[0], 1)))
        d = coordinates(construction, U, X) - np.repeat(part, S, axis=0)
        d = np.where(scale == 1.0, np.angle(np.exp(1j * d)), d) / scale
        out[k0:k0 + block] = np.abs(d).max(axis=1).reshape(part.shape[0], S)
    return out


def check_shape(construction: Construction, path: np.ndarray) -> None:
    """A PathError unless `path` is `(K, c)` (K >= 2, the linkage's coordinates) and finite."""
    names = coordinate_names(construction)
    if path.ndim != 2 or path.shape[0] < 2 or path.shape[1] != len(names):
        raise PathError(f"`path` of this linkage is K x {len(names)} (K >= 2), one row per sample of its coordinates "
                        f"{names}, got shape {list(path.shape)}", "path")
    if not np.isfinite(path).all():
        k = int(np.flatnonzero(~np.isfinite(path).all(axis=1))[0])
        raise PathError(f"`path[{k}]` is not finite", "path")


def _signs_of(construction: Construction, path: np.ndarray) -> list[list[int]]:
    """Per sample, the sign rows (indices into `all_signs`) whose assembly it is; a PathError for a
    sample that is none."""
    far = _assemblies(construction, path)
    out = []
    for k in range(path.shape[0]):
        rows = np.flatnonzero(far[k] <= INPUT_CLOSURE_TOL).tolist()
        if not rows:
            raise PathError(f"`path[{k}]` is no assembly of the linkage: its coordinates are {far[k].min():.3g} (radians or "
                            f"longest links) from the nearest at its inputs, more than {INPUT_CLOSURE_TOL:g}", "path")
        out.append(rows)
    return out


def given_plan(construction: Construction, circuits: Circuits | None, path: np.ndarray, max_step: float,
               max_samples: int | None, describe: Callable[[int], str] | None = None) -> LinkagePlan:
    """The plan of a given `path` `(K, c)` (coordinates, angles in radians): `circuits` the one
    input's (None with two or more inputs); its samples within `max_step`; `describe(k)` words a
    two-solution step for the messages."""
    path = np.asarray(path, dtype=float)
    check_shape(construction, path)
    words = describe or (lambda k: f"step {k}")
    candidates = _signs_of(construction, path)
    signs = all_signs(len(construction.signed))
    if circuits is None:
        legs = _legs_over_inputs(construction, path, candidates, signs, words)
        circuit: dict = {}
    else:
        legs, circuit = _legs_on_circuits(construction, circuits, path, candidates, signs, words)
    sampler = LegSampler(construction, max_step, max_samples)
    Q, X, sg, starts = join(sampler, legs)
    dead = []
    for i in range(1, len(legs)):
        if legs[i - 1].signs != legs[i].signs:
            if circuits is None:
                raise AssertionError("a flip over two or more inputs is refused before this")
            dead.append({"sample": starts[i], "root": junction(circuits, legs[i - 1], legs[i])})
    return LinkagePlan(True, Q, X, sg, circuit, dead, stats={"samples": int(Q.shape[0]), "segments": len(legs),
                                                             "given": int(path.shape[0])})


def _flips(a: np.ndarray, b: np.ndarray) -> list[int]:
    return np.flatnonzero(a != b).tolist()


def _legs_over_inputs(construction: Construction, path: np.ndarray, candidates: list[list[int]], signs: np.ndarray,
                      words: Callable[[int], str]) -> list[Leg]:
    """Two or more inputs: one assembly throughout, every step certified inside."""
    a = len(construction.linkage.inputs)
    common = set(candidates[0]).intersection(*candidates[1:])
    if not common:
        k = next(k for k in range(1, len(candidates)) if not set(candidates[0]).intersection(*candidates[1:k + 1]))
        flipped = _flips(signs[candidates[k - 1][0]], signs[candidates[k][0]])
        raise PathError(f"`path` changes its assembly between samples {k - 1} and {k} ({', '.join(words(j) for j in flipped)} "
                        "flips): with two or more inputs a given path must keep one assembly (nbar's own plans flip at "
                        "dead curves)", "path")
    row = min(common)
    lines = Lines(construction)
    legs = []
    for k in range(path.shape[0] - 1):
        p, q = path[k, :a], path[k + 1, :a]
        found = lines.first_uncertified(p, q, signs[row])
        if found is not None:
            steps = ", ".join(words(j) for j in found[1])
            raise PathError(f"`path` between samples {k} and {k + 1}: the straight step of the inputs is not certified on "
                            f"one branch ({steps} may reach its dead curve there): give samples closer together", "path")
        legs.append(Leg(tuple(int(s) for s in signs[row]), tuple(p), tuple(q)))
    return legs


def _legs_on_circuits(construction: Construction, circuits: Circuits, path: np.ndarray, candidates: list[list[int]],
                      signs: np.ndarray, words: Callable[[int], str]) -> tuple[list[Leg], dict]:
    """One input: each step on one arc, the assembly changing only at a sample on a dead point
    (where both assemblies give its coordinates, so a step from it may take either)."""
    u = path[:, 0]
    slack = ON_DEAD_POINT_RTOL * circuits.period
    for k in range(u.size):  # an assembly exists only on its arcs (where a step is below 0 its constructions hold it in line)
        rows = [r for r in candidates[k] if any(circuits.locate(v, signs[r]) is not None for v in (u[k] - slack, u[k], u[k] + slack))]
        if not rows:
            raise PathError(f"`path[{k}]` is no assembly of the linkage: no branch of its assembly holds the input's value "
                            f"{u[k]:.9g}", "path")
        candidates[k] = rows
    legs: list[Leg] = []
    arcs: list[Arc] = []
    for k in range(u.size - 1):
        common = [r for r in candidates[k] if r in candidates[k + 1]]
        if not common:
            flipped = _flips(signs[candidates[k][0]], signs[candidates[k + 1][0]])
            raise PathError(f"`path` changes its assembly between samples {k} and {k + 1} "
                            f"({', '.join(words(j) for j in flipped)} flips) away from a dead point: a flip must happen at "
                            "a sample on the dead point, where the two assemblies coincide", "path")
        found = next(((arc, row) for row in common if (arc := _arc_holding(circuits, signs[row], u[k], u[k + 1])) is not None),
                     None)
        if found is None:
            raise PathError(f"`path` between samples {k} and {k + 1}: the input's step from {u[k]:.9g} to {u[k + 1]:.9g} "
                            "leaves the branch both samples are on (it would pass a dead point or a limit): give samples "
                            "along the motion, each dead point it passes among them", "path")
        arc, _ = found
        arcs.append(arc)
        legs.append(Leg(arc.signs, (float(u[k]),), (float(u[k + 1]),), _flat_end(circuits, arc, u[k]),
                        _flat_end(circuits, arc, u[k + 1])))
    return legs, {"start": arcs[0].circuit, "goal": arcs[-1].circuit, "count": circuits.count}


def _arc_holding(circuits: Circuits, sg: np.ndarray, u0: float, u1: float) -> Arc | None:
    """The arc of sign vector `sg` that holds the whole step of the input from `u0` to `u1`."""
    arc = circuits.locate(0.5 * (u0 + u1), sg)
    if arc is None:
        return None
    if arc.full_turn:
        return arc
    v = circuits.lift(arc, u0)
    slack = ON_DEAD_POINT_RTOL * circuits.period
    if v is None or not arc.lo - slack <= v + (u1 - u0) <= arc.hi + slack:
        return None
    return arc


def _flat_end(circuits: Circuits, arc: Arc, u: float) -> int:
    """The step whose dead point ends `arc` at input `u` (-1: none): a step ending there is placed
    with it in line."""
    for end in arc.ends or ():
        if end.kind != "dead":
            continue
        r = circuits.roots[end.root]
        d = u - r.value
        if circuits.periodic:
            d = (d + 0.5 * circuits.period) % circuits.period - 0.5 * circuits.period
        if abs(d) <= ON_DEAD_POINT_RTOL * circuits.period or r.lo <= u <= r.hi:
            return r.step
    return -1
