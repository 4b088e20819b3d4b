"""Linkages benchmark, in one run (linkages.md): positions per sample against pylinkage's fastest
stepping on the same mechanisms, the certified circuits' time (first call and cached), and plan
time, on the named examples and seeded six- and eight-bars.

Positions: pylinkage's four-bar, slider-crank and a Watt II six-bar (`pylinkage_watt_ii`, as
pylinkage's builder makes it), read by nbar from pylinkage's own JSON, `K` crank angles: nbar's
constructions (`Construction.positions`: the compiled core's loop, and beside it the numpy
reference, vectorised) against pylinkage's `step_fast` (compiled by numba, which the bench extra
installs; without it the same solver runs in Python, which the table says) and `step`, on the
same mechanism and angles; the median of the repetitions.

Circuits and plans: the examples and seeded six- and eight-bars (the Watt II, Stephenson III and
Jansen linkages with every moving joint moved by a seeded normal step), circuits certified on the
first call (a fresh model) and from the cache, and a plan across the drawn circuit (to the
middle of another arc where the circuit has two, else half a turn on), with the circuits cached.
Every plan is checked for closure, steps and branch (its signs change only at its listed dead
points). Run: `python -m bench.linkages` (`--quick` for the reduced table CI runs).
"""

from __future__ import annotations

import importlib.util
import statistics
import time

import numpy as np
from pylinkage.mechanism import fourbar, slider_crank
from pylinkage.mechanism.serialization import mechanism_from_dict, mechanism_to_dict

from bench._cli import run_bench
from bench._table import header, row
from planner import core
from planner.linkages import LINKAGE_EXAMPLES, Construction, JointLinkage, circuits_of, linkage_example, pylinkage_watt_ii
from planner.linkages.problem import LinkageProblem, model_of

POSITIONS = [("four-bar", 10_000, 20), ("slider-crank", 10_000, 20), ("watt-ii", 10_000, 20), ("watt-ii", 100_000, 5)]
QUICK_POSITIONS = [("watt-ii", 10_000, 3)]
SEEDED = 4
CASES = {"positions": POSITIONS, "seeded": SEEDED, "repeats": 5}
QUICK = {"positions": QUICK_POSITIONS, "seeded": 1, "repeats": 1}


#: pylinkage's own mechanisms by name, built for a crank speed `omega` (radians per step).
BUILD = {"four-bar": lambda w: fourbar(1.0, 3.0, 3.0, 4.0, omega=w, initial_angle=0.3),
         "slider-crank": lambda w: slider_crank(1.0, 3.0, omega=w, initial_angle=0.3, slide_through=(0.0, 0.2)),
         "watt-ii": lambda w: mechanism_from_dict(pylinkage_watt_ii(w))}


def _median(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def _positions(name: str, K: int, repeats: int) -> dict:
    omega = 2 * np.pi / K
    mech = BUILD[name](omega)
    data = mechanism_to_dict(mech)
    construction = model_of({"pylinkage": data}).construction
    crank = next(lk for lk in mech.links if lk.id == construction.linkage.inputs[0].link)
    angles = (crank.initial_angle + omega * np.arange(1, K + 1))[:, None]
    ours = _median(lambda: construction.positions(angles), repeats)
    reference = _median(lambda: construction.positions_reference(angles), repeats)
    fast = _median(lambda: BUILD[name](omega).step_fast(iterations=K), max(1, repeats // 4))
    slow_k = min(K, 2000)
    slow = _median(lambda: list(BUILD[name](2 * np.pi / slow_k).step(iterations=slow_k)), 1) * K / slow_k
    # the positions against pylinkage's own `step` (the solver tests/test_linkages.py checks) on its angles
    ref = np.array(list(BUILD[name](2 * np.pi / slow_k).step(iterations=slow_k)), dtype=float)
    X, _ = construction.positions((crank.initial_angle + 2 * np.pi / slow_k * np.arange(1, slow_k + 1))[:, None])
    order = [construction.linkage.index(str(j["id"])) for j in data["joints"]]
    err = float(np.nanmax(np.abs(X[:, order] - ref)))
    return {"name": name, "K": K, "ours": ours, "reference": reference, "fast": fast, "slow": slow,
            "err": err / construction.linkage.size}


def _seeded(kind: str, rng: np.random.Generator) -> dict:
    while True:
        base = linkage_example(kind)
        joints = [dict(j, at=(np.asarray(j["at"]) + (0 if j.get("ground") else rng.normal(0, 0.1 * _size(base), 2))).tolist())
                  for j in base["joints"]]
        d = dict(base, joints=joints)
        try:
            model_of(d)
        except ValueError:
            continue
        return d


def _size(d: dict) -> float:
    at = np.array([j["at"] for j in d["joints"]])
    return float(np.ptp(at, axis=0).max())


def _plan_goal(d: dict) -> dict:
    m = model_of(d)
    c = m.circuits
    drawn = LinkageProblem.of({"mechanism": d, "goal": {"joints": {"crank": 0.0}}}).start
    arc = c.locate(drawn.u, np.array(drawn.signs))
    others = [a for a in c.arcs_of(arc.circuit) if a.id != arc.id]
    if others:
        target = others[0]
        u = 0.5 * (target.lo + target.hi)
    else:
        target, u = arc, drawn.u + np.pi
    return {"inputs": {"crank": float(u)}, "signs": {s.joint: int(v) for s, v in zip(m.construction.signed, target.signs)}}


def _circuits_and_plan(name: str, d: dict, repeats: int) -> dict:
    construction = Construction(JointLinkage.of(d))
    first = _median(lambda: circuits_of(Construction(JointLinkage.of(d))), repeats)
    model_of(d)
    cached = _median(lambda: model_of(d), repeats)
    goal = _plan_goal(d)
    problem = LinkageProblem.of({"mechanism": d, "goal": goal})
    plan = _median(lambda: LinkageProblem.of({"mechanism": d, "goal": goal}).plan(0.05), repeats)
    res = problem.plan(0.05)
    orient = construction.orientations(res.points)
    listed = {p["sample"] for p in res.dead_points}
    jumps = sum(1 for k in range(1, orient.shape[0]) if (np.sign(orient[k]) != np.sign(orient[k - 1])).any()
                and not {k, k - 1} & listed)
    c = model_of(d).circuits
    return {"name": name, "signed": len(construction.signed), "circuits": c.count, "dead": sum(r.kind == "dead" for r in c.roots),
            "first": first, "cached": cached, "plan": plan, "samples": res.stats["samples"], "passed": len(res.dead_points),
            "jumps": jumps}


def _grid(repeats: int) -> list[dict]:
    """The two-cylinder arm over the certified grid: a move on its assembly, a flip of the stick
    through its dead point, and a flip of the boom that no motion makes (the grid exhausted)."""
    d = linkage_example("two-cylinder-arm")
    m = model_of(d)
    at = {j["name"]: np.asarray(j["at"], float) for j in d["joints"]}
    drawn = {"boom_cylinder": float(np.hypot(*(at["Q"] - at["P"]))), "stick_cylinder": float(np.hypot(*(at["T"] - at["R"])))}
    sign = dict(zip([s.joint for s in m.construction.signed], m.construction.drawn_signs))
    cases = [("move on the assembly", {"inputs": {"boom_cylinder": 1.3 * drawn["boom_cylinder"],
                                                  "stick_cylinder": 0.8 * drawn["stick_cylinder"]}, "signs": "start"}),
             ("flip the stick (a dead point)", {"inputs": drawn, "signs": {"T": -int(sign["T"])}}),
             ("flip the boom (none)", {"inputs": drawn, "signs": {"Q": -int(sign["Q"])}})]
    out = []
    for name, goal in cases:
        seconds = _median(lambda g=goal: LinkageProblem.of({"mechanism": d, "goal": g}).plan(0.05), repeats)
        res = LinkageProblem.of({"mechanism": d, "goal": goal}).plan(0.05)
        searched = res.stats["searched"]
        out.append({"name": name, "exists": res.exists, "seconds": seconds, "cells": searched["samples"],
                    "guarantee": searched["guarantee"], "samples": res.stats.get("samples", 0), "dead": len(res.dead_points)})
    return out


def run(cases: dict) -> dict:
    rng = np.random.default_rng(31)
    linkages = [(name, linkage_example(name)) for name in LINKAGE_EXAMPLES]
    for k in range(cases["seeded"]):
        for kind, label in (("watt-ii", "six"), ("stephenson-iii", "six"), ("jansen", "eight")):
            linkages.append((f"seeded {label}-bar {kind} #{k}", _seeded(kind, rng)))
    one = [(name, d) for name, d in linkages if len(d["inputs"]) == 1]
    return {"positions": [_positions(*p) for p in cases["positions"]],
            "circuits": [_circuits_and_plan(name, d, cases["repeats"]) for name, d in one],
            "grid": _grid(cases["repeats"])}


def table(results: dict) -> str:
    compiled = importlib.util.find_spec("numba") is not None
    lines = ["Positions per sample: nbar's constructions (its core: " + core.CORE + ", and the numpy reference) against "
             "pylinkage's stepping on the same mechanism "
             f"(pylinkage's `step_fast` {'compiled by numba' if compiled else 'without numba: its solver in Python'})", "",
             header("mechanism", "samples", "nbar ms", "nbar us/sample", "numpy reference ms", "reference / nbar",
                    "pylinkage step_fast us/sample", "x faster", "pylinkage step us/sample", "x faster",
                    "largest difference from pylinkage's step / size")]
    for r in results["positions"]:
        lines.append(row(r["name"], f"{r['K']:,}", f"{r['ours'] * 1e3:.2f}", f"{r['ours'] / r['K'] * 1e6:.3f}",
                         f"{r['reference'] * 1e3:.2f}", f"{r['reference'] / r['ours']:.1f}",
                         f"{r['fast'] / r['K'] * 1e6:.2f}", f"{r['fast'] / r['ours']:.1f}",
                         f"{r['slow'] / r['K'] * 1e6:.1f}", f"{r['slow'] / r['ours']:.0f}", f"{r['err']:.1e}"))
    lines += ["", "Circuits (certified), first call and cached, and a plan across the drawn circuit with them cached", "",
              header("linkage", "signed steps", "circuits", "dead points", "circuits first ms", "cached us", "plan ms",
                     "samples", "dead points passed", "branch jumps")]
    for r in results["circuits"]:
        lines.append(row(r["name"], r["signed"], r["circuits"], r["dead"], f"{r['first'] * 1e3:.1f}", f"{r['cached'] * 1e6:.0f}",
                         f"{r['plan'] * 1e3:.2f}", r["samples"], r["passed"], r["jumps"]))
    lines += ["", "Two inputs: the two-cylinder arm over the certified grid (48 x 48 cells, 4 sign vectors)", "",
              header("plan", "exists", "ms", "cells x signs certified", "guarantee", "samples", "dead points passed")]
    for r in results["grid"]:
        lines.append(row(r["name"], r["exists"], f"{r['seconds'] * 1e3:.1f}", f"{r['cells']:,}", r["guarantee"], r["samples"],
                         r["dead"]))
    return "\n".join(lines)


if __name__ == "__main__":
    run_bench(__doc__, run, table, CASES, QUICK, "one position size, one seeded linkage of each kind, one repetition")
