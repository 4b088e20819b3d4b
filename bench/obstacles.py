"""Obstacles benchmark, in one run: planning among obstacles against OMPL's constrained
RRTConnect on the same problems, then the certified clearance check (`planner.check_clearance`)
against the plan it checks, by size.

Planning: seeded six-, ten- and twenty-bars (`planner.random`, connected lengths) with 1-8
discs and convex pentagons that the obstacle-free plan runs into (`blocking_obstacles`); some
of these have a winding certificate. nbar plans among them (`planner.plan(obstacles=...)`, its
search for at most `BUDGET` s); OMPL's RRTConnect in the projected and the atlas state spaces
(`bench/_ompl.py`) gets the same problems and `BUDGET` s, with a state validity check that
rejects a configuration within the margin of an obstacle, and its path counts as solved only
when, projected onto closure and resampled to `max_step`, it passes the same certified check
(`check_clearance`, between samples too). Per planner: problems solved, certified "no path",
null answers (nbar: nothing found and no certificate), false "no path" (nbar said no where a
peer found a certified path: must be 0), the median time over its solved problems, the median
ratio of nbar's time to the peer's on the problems both solved, and the least clearance of any
solved path at 10x resampling (by the planner's closed-form distances).

The parts of nbar's answers that do not depend on the search: for each problem nbar answered by
a search (the obstacle-free path collides, no certificate applies) and OMPL `PHASES_PEER` solved
too, each part every such answer has, timed alone: the obstacle-free plan, the check of both
ends, the certified check that finds the obstacle-free path's collision, the winding numbers, and
the path contract and certified check of the path found; their sum against a tenth of OMPL's
time on that problem (the planning target).

The grid: one seeded six-bar per seed with 3 such obstacles, planned with the default search;
of the answers the grid gave (RRT-Connect's first try found nothing), how many found a path,
how many exhausted the grid (null with the resolution guarantee), how many ran out of time,
and their times.

Refining: six-bars with 3 discs their free plan runs into, planned among them, then refined
with 100 knots (`refine.refine(obstacles=...)`, the transcription built by a first call): the
median time, the answers refined rather than fallbacks, and the answers clear at 10x.

The check: each row takes seeded connected problems (`planner.random`), plans them (fast
strategy, the default `max_step`) and places `m` obstacles (alternately discs and pentagons,
sized to the linkage's swept box) beside the swept box, clear of every sample but within reach
of the check's travel bound, so that steps are split and distances measured, not just bounded
away. Medians over the
repetitions: the plan's time, the check's (and the check's on the compiled core's numpy twins,
`planner.core.reference()`, in the same run), their ratio, the samples the check added, and the
time to evaluate cos and sin of the certified path once (its `(K', n)` samples, `bench._floor`)
against the plan's, on one thread (the plan and the check use the planner's threads): what
any check of that path costs at least.
Run: `python -m bench.obstacles` (needs the `bench` extra for OMPL; add `--quick` for the
reduced tables CI runs).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

import planner
import refine
from bench._cli import run_bench
from bench._floor import best_of, trig_floor
from bench._ompl import SPACES, ompl_plan
from bench._table import header, row
from planner import core
from planner.obstacles import check_ends, link_clearance, winding_numbers
from planner.random import blocking_obstacles, random_problem

# the check: (n links, m obstacles, repetitions)
CHECKS = [(6, 1, 50), (6, 8, 50), (20, 8, 20), (100, 10, 10), (1000, 10, 3), (10000, 10, 2)]
QUICK_CHECKS = [(6, 8, 5), (100, 10, 2), (1000, 10, 1)]
# planning: (n links, obstacle counts, problems per count)
PLANS = [(6, (1, 3, 8), 5), (10, (3,), 4), (20, (3,), 3)]
QUICK_PLANS = [(6, (3,), 2), (10, (3,), 1)]
#: Seconds each planner may search per problem (CI's reduced run: `QUICK_BUDGET`).
BUDGET = 30.0
QUICK_BUDGET = 1.0
# refining among obstacles: (n links, discs, knots, problems)
REFINES = [(6, 3, 100, 15)]
QUICK_REFINES = [(6, 3, 100, 3)]
# the grid's answers: (n links, obstacles, seeds), one problem per seed
GRIDS = (6, 3, range(30))
QUICK_GRIDS = (6, 3, range(6))
CASES = {"plans": PLANS, "grids": GRIDS, "checks": CHECKS, "refines": REFINES, "budget": BUDGET}
QUICK = {"plans": QUICK_PLANS, "grids": QUICK_GRIDS, "checks": QUICK_CHECKS, "refines": QUICK_REFINES,
         "budget": QUICK_BUDGET}
MAX_STEP = planner.DEFAULT_MAX_STEP
#: The peer whose time the phases of nbar's answers are set against (the target: 1/10 of it).
PHASES_PEER = "projected"
#: Each phase of nbar's answers is timed alone, best of this many runs.
PHASE_REPEATS = 20


def plan_problems(n: int, count: int, problems: int, seed: int) -> list[tuple[planner.random.Problem, list[dict]]]:
    """`problems` seeded problems of `n` links with `count` obstacles their free plan runs into."""
    rng = np.random.default_rng(seed)
    out: list = []
    while len(out) < problems:
        p = random_problem(n, "connected", rng)
        specs = blocking_obstacles(p, count, rng)
        if specs is not None:
            out.append((p, specs))
    return out


def clearance_10x(lengths: np.ndarray, path: np.ndarray, obstacles: planner.Obstacles) -> float:
    """The least distance of a moving link to an obstacle at 10x resampling of `path (K, n)`."""
    t = np.arange(10) / 10
    inner = path[:-1, None, :] + t[None, :, None] * np.diff(path, axis=0)[:, None, :]
    rows = planner.project_closure(lengths, np.concatenate([inner.reshape(-1, path.shape[1]), path[-1:]]))
    dist, _ = link_clearance(planner.Linkage(lengths), rows, obstacles)
    return float(dist[:, 1:].min())


def _ours(p, obstacles: planner.Obstacles, budget: float) -> dict:
    began = time.perf_counter()
    res = planner.plan(p.lengths, p.start, p.goal, obstacles=obstacles, search_seconds=budget)
    seconds = time.perf_counter() - began
    clear = clearance_10x(p.lengths, res.path, obstacles) if res.exists else float("nan")
    found = res.path[res.clearance.kept] if res.exists else None  # the path as the answer's search assembled it
    return {"answer": res.exists, "seconds": seconds, "clearance": clear, "searched": res.searched is not None,
            "path": found, "how": res.moves[0].kind if res.exists else (res.certificate or {}).get("kind", "null")}


def _phases(p, obstacles: planner.Obstacles, path: np.ndarray) -> dict:
    """The parts of nbar's answer by a search that do not depend on the search, each timed alone
    (best of `PHASE_REPEATS`): the obstacle-free plan, the check of both ends, the certified check
    that finds the obstacle-free path's collision, the winding numbers, and the path contract and
    certified check of the path found `(K, n)` (the search's own, before the check added any samples)."""
    linkage = planner.Linkage(p.lengths)
    free = planner.plan(p.lengths, p.start, p.goal).path

    def failing_check() -> None:
        try:
            planner.check_clearance(linkage, free, obstacles, MAX_STEP)
        except planner.CollisionError:
            return
        raise RuntimeError("the obstacle-free path was expected to collide")

    def found_check() -> None:
        linkage.check_path(path, MAX_STEP, start=p.start, goal=p.goal)
        planner.check_clearance(linkage, path, obstacles, MAX_STEP)

    return {"plan": best_of(lambda: planner.plan(p.lengths, p.start, p.goal), PHASE_REPEATS),
            "ends": best_of(lambda: check_ends(linkage, obstacles, {"start": p.start, "goal": p.goal}), PHASE_REPEATS),
            "failing": best_of(failing_check, PHASE_REPEATS),
            "winding": best_of(lambda: winding_numbers(linkage, np.stack([p.start, p.goal]), obstacles), PHASE_REPEATS),
            "found": best_of(found_check, PHASE_REPEATS)}


def _peer(p, obstacles: planner.Obstacles, space: str, budget: float) -> dict:
    linkage = planner.Linkage(p.lengths)

    def valid(theta: np.ndarray) -> bool:
        dist, _ = link_clearance(linkage, theta, obstacles)
        return bool(dist[0, 1:].min() > obstacles.margin)

    run = ompl_plan(p.lengths, p.start, p.goal, space, budget, valid)
    if not run.solved:
        return {"answer": None, "seconds": run.seconds, "clearance": float("nan"), "how": "timeout"}
    try:
        path = refine.closed_path(linkage.lengths, run.path, MAX_STEP)
        path[-1] = p.goal + 2 * np.pi * np.round((path[-1] - p.goal) / (2 * np.pi))
        certified = planner.check_clearance(linkage, path, obstacles, MAX_STEP).path
    except (planner.PlannerError, ValueError):
        return {"answer": None, "seconds": run.seconds, "clearance": float("nan"), "how": "not certified"}
    return {"answer": True, "seconds": run.seconds, "clearance": clearance_10x(p.lengths, certified, obstacles),
            "how": "certified"}


def run_plans(cases: list, budget: float) -> tuple[list[dict], list[dict]]:
    """Every planner on every problem of `cases`: one row per (n, planner); and, for each problem
    nbar answered by a search and OMPL `PHASES_PEER` solved too, nbar's `_phases` there."""
    rows, phases = [], []
    for n, counts, problems in cases:
        runs: dict[str, list[dict]] = {"nbar": [], **{f"OMPL {s}": [] for s in SPACES}}
        for count in counts:
            for k, (p, specs) in enumerate(plan_problems(n, count, problems, seed=7000 + 100 * n + count)):
                obstacles = planner.Obstacles.of(specs)
                ours = _ours(p, obstacles, budget)
                runs["nbar"].append(ours)
                for space in SPACES:
                    runs[f"OMPL {space}"].append(_peer(p, obstacles, space, budget))
                peer = runs[f"OMPL {PHASES_PEER}"][-1]
                if ours["answer"] and ours["searched"] and peer["answer"]:
                    phases.append({"n": n, "m": count, "problem": k, "peer": peer["seconds"], "nbar": ours["seconds"],
                                   **_phases(p, obstacles, ours["path"])})
        ours = runs["nbar"]
        for name, got in runs.items():
            solved = [r for r in got if r["answer"]]
            both = [o["seconds"] / r["seconds"] for o, r in zip(ours, got, strict=True) if o["answer"] and r["answer"]]
            false_no = sum(1 for i, r in enumerate(ours) if r["answer"] is False
                           and any(runs[k][i]["answer"] for k in runs if k != "nbar"))
            rows.append({"n": n, "planner": name, "problems": len(got), "solved": len(solved),
                         "no_path": sum(1 for r in got if r["answer"] is False),
                         "null": sum(1 for r in got if r["answer"] is None), "false_no": false_no if name == "nbar" else 0,
                         "median": statistics.median([r["seconds"] for r in solved]) if solved else float("nan"),
                         "ratio": statistics.median(both) if both and name != "nbar" else float("nan"),
                         "clearance": min((r["clearance"] for r in solved), default=float("nan"))})
    return rows, phases


def plans_table(rows: list[dict], budget: float) -> str:
    lines = [f"Planning among obstacles ({budget:g} s per planner and problem):", "",
             header("links", "planner", "problems", "solved", "certified no path", "null", "false no path",
                    "median s (solved)", "nbar / peer (both solved, median)", "least clearance at 10x")]
    for r in rows:
        lines.append(row(r["n"], r["planner"], r["problems"], r["solved"], r["no_path"], r["null"], r["false_no"],
                         f"{r['median']:.3g}", "" if np.isnan(r["ratio"]) else f"{r['ratio']:.3g}",
                         f"{r['clearance']:.3g}"))
    return "\n".join(lines)


def _obstacles(rng: np.random.Generator, joints: np.ndarray, m: int) -> list[dict]:
    """`m` obstacles beside the box the joints `(K, n + 1, 2)` sweep (0.05-0.3 of its size away)."""
    lo, hi = joints.reshape(-1, 2).min(axis=0), joints.reshape(-1, 2).max(axis=0)
    size = float((hi - lo).max())
    out: list[dict] = []
    for k in range(m):
        side = rng.integers(4)
        along = rng.uniform(lo, hi)
        gap = rng.uniform(0.05, 0.3) * size
        centre = along.copy()
        centre[side % 2] = hi[side % 2] + gap if side < 2 else lo[side % 2] - gap
        r = 0.02 * size
        if k % 2:
            out.append({"disc": {"center": centre.tolist(), "radius": r}})
        else:
            angles = np.linspace(0, 2 * np.pi, 5, endpoint=False) + rng.uniform(0, 1)
            out.append({"polygon": (centre + r * np.stack([np.cos(angles), np.sin(angles)], axis=1)).tolist()})
    return out


def discs_on(p, count: int, rng: np.random.Generator) -> list[dict] | None:
    """`count` discs the obstacle-free plan of `p` runs into (`blocking_obstacles`' discs)."""
    specs = blocking_obstacles(p, 2 * count - 1, rng)
    return None if specs is None else [s for s in specs if "disc" in s]


def run_refines(cases: list) -> list[dict]:
    """Refining the plan among discs: the median time of `refine.refine` (its transcription built
    by a first call), how many answers were refined rather than fallbacks, and whether every
    answer was clear at 10x resampling."""
    import refine

    rows = []
    for n, count, knots, problems in cases:
        rng = np.random.default_rng(9000 + n)
        times, refined, clear = [], 0, []
        while len(times) < problems:
            p = random_problem(n, "connected", rng)
            specs = discs_on(p, count, rng)
            if specs is None:
                continue
            obstacles = planner.Obstacles.of(specs)
            planned = planner.plan(p.lengths, p.start, p.goal, obstacles=obstacles)
            if not planned.exists:
                continue
            refine.refine(p.lengths, planned.path, knots=knots, obstacles=obstacles)  # builds what it caches
            began = time.perf_counter()
            out = refine.refine(p.lengths, planned.path, knots=knots, obstacles=obstacles)
            times.append(time.perf_counter() - began)
            refined += out.status != refine.Status.FALLBACK
            clear.append(clearance_10x(p.lengths, out.path, obstacles) > obstacles.margin)
        rows.append({"n": n, "discs": count, "knots": knots, "problems": problems, "median": statistics.median(times),
                     "refined": refined, "clear": sum(clear)})
    return rows


def refines_table(rows: list[dict]) -> str:
    lines = [header("links", "discs", "knots", "problems", "refine, ms (median)", "refined (not fallback)",
                    "clear at 10x")]
    for r in rows:
        lines.append(row(r["n"], r["discs"], r["knots"], r["problems"], f"{r['median'] * 1e3:.1f}", r["refined"], r["clear"]))
    return "\n".join(lines)


def run_grids(case: tuple[int, int, range]) -> dict:
    """Six-bars whose search falls to the grid (RRT-Connect's first try found nothing): one
    seeded problem per seed (`random_problem`, then `blocking_obstacles` from the same
    generator), planned among its obstacles with the default search. The grid's answers: paths
    found, grids exhausted (null with the resolution guarantee) and grids out of time, with
    their times."""
    n, count, seeds = case
    found, exhausted, timed_out = [], [], []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        p = random_problem(n, "connected", rng)
        specs = blocking_obstacles(p, count, rng)
        if specs is None:
            continue
        began = time.perf_counter()
        res = planner.plan(p.lengths, p.start, p.goal, obstacles=planner.Obstacles.of(specs))
        seconds = time.perf_counter() - began
        if res.searched is None or res.searched["method"] != "grid":
            continue
        if res.exists:
            found.append(seconds)
        else:
            (exhausted if res.searched["guarantee"] == "resolution" else timed_out).append(seconds)
    return {"n": n, "m": count, "problems": len(seeds), "found": found, "exhausted": exhausted, "timed_out": timed_out}


def grids_table(r: dict) -> str:
    def median(xs: list[float]) -> str:
        return f"{statistics.median(xs):.3g}" if xs else "nan"

    every = r["found"] + r["exhausted"] + r["timed_out"]
    lines = [header("links", "obstacles", "problems", "grid answers", "paths found", "exhausted (resolution guarantee)",
                    "out of time", "median s (exhausted)", "median s (grid answers)", "max s (grid answers)"),
             row(r["n"], r["m"], r["problems"], len(every), len(r["found"]), len(r["exhausted"]), len(r["timed_out"]),
                 median(r["exhausted"]), median(every), f"{max(every):.3g}" if every else "nan")]
    return "\n".join(lines)


def run(cases: dict) -> dict:
    plans, phases = run_plans(cases["plans"], cases["budget"])
    return {"plans": plans, "phases": phases, "grids": run_grids(cases["grids"]), "refines": run_refines(cases["refines"]),
            "checks": run_checks(cases["checks"]), "budget": cases["budget"]}


def _fixed(r: dict) -> float:
    """Seconds of a `_phases` row's five parts together."""
    return r["plan"] + r["ends"] + r["failing"] + r["winding"] + r["found"]


def phases_table(rows: list[dict]) -> str:
    """nbar's parts that do not depend on the search, against a tenth of the peer's time, and the
    lower bound they put on nbar's median ratio to the peer."""
    lines = [header("links", "obstacles", "problem", f"OMPL {PHASES_PEER}, ms", "1/10 of it, ms", "nbar, ms",
                    "obstacle-free plan", "ends", "failing check", "winding numbers", "check of the path found",
                    "these five, ms", "these five / (OMPL / 10)")]
    for r in rows:
        lines.append(row(r["n"], r["m"], f"#{r['problem']}", f"{r['peer'] * 1e3:.1f}", f"{r['peer'] * 1e2:.2f}",
                         f"{r['nbar'] * 1e3:.1f}", *(f"{r[k] * 1e3:.2f}" for k in ("plan", "ends", "failing", "winding", "found")),
                         f"{_fixed(r) * 1e3:.2f}", f"{_fixed(r) / (r['peer'] / 10):.2f}"))
    if not rows:
        return "\n".join(lines + ["", f"No problem was answered by a search and solved by OMPL {PHASES_PEER} too."])
    over = sum(1 for r in rows if _fixed(r) > r["peer"] / 10)
    lines += ["", f"These five alone take longer than 1/10 of OMPL's time on {over} of the {len(rows)} problems. nbar's "
              "time on a problem is at least theirs, and a median is at least the median of lower bounds, so nbar's median "
              "ratio to OMPL's is at least:"]
    for n in sorted({r["n"] for r in rows}):
        bounds = [_fixed(r) / r["peer"] for r in rows if r["n"] == n]
        lines.append(f"- {n} links: {statistics.median(bounds):.3f} (over {len(bounds)} problem{'s' * (len(bounds) != 1)})")
    return "\n".join(lines)


def run_checks(cases: list) -> list[dict]:
    rng = np.random.default_rng(2026)
    results = []
    for n, m, reps in cases:
        plans, checks, added, ratios, floors, references = [], [], [], [], [], []
        for _ in range(20 * reps):
            if len(plans) == reps:
                break
            p = random_problem(n, "connected", rng)
            began = time.perf_counter()
            path = planner.plan(p.lengths, p.start, p.goal).path
            plan_s = time.perf_counter() - began
            specs = _obstacles(rng, planner.Linkage(p.lengths).joint_positions(path), m)
            began = time.perf_counter()
            try:
                c = planner.check_clearance(p.lengths, path, specs)
            except planner.CollisionError:
                continue  # an obstacle the travel bound cannot clear: draw another problem
            check_s = time.perf_counter() - began
            if core.kernels() is not None:
                with core.reference():
                    began = time.perf_counter()
                    planner.check_clearance(p.lengths, path, specs)
                    references.append(time.perf_counter() - began)
            plans.append(plan_s)
            checks.append(check_s)
            ratios.append(check_s / plan_s)
            added.append(c.added)
            floors.append(trig_floor(c.path.shape) / plan_s)
        if len(plans) < reps:
            raise RuntimeError(f"{n} links, {m} obstacles: only {len(plans)} of {20 * reps} problems were certified clear")
        results.append({"n": n, "m": m, "reps": reps, "plan": statistics.median(plans), "check": statistics.median(checks),
                        "reference": statistics.median(references) if references else float("nan"),
                        "ratio": statistics.median(ratios), "added": statistics.median(added),
                        "floor": statistics.median(floors)})
    return results


def table(results: dict) -> str:
    return (plans_table(results["plans"], results["budget"])
            + "\n\nnbar's answers by a search, the parts that do not depend on the search (problems OMPL "
            + f"{PHASES_PEER} solved too):\n\n" + phases_table(results["phases"]) + "\n\nSix-bars answered by the grid:\n\n"
            + grids_table(results["grids"]) + "\n\nRefining among discs:\n\n"
            + refines_table(results["refines"]) + "\n\nThe certified check:\n\n" + checks_table(results["checks"]))


def checks_table(results: list[dict]) -> str:
    lines = [header("links", "obstacles", "problems", "plan, ms (median)", f"check, ms (median, {core.CORE} core)",
                    "check on the numpy reference, ms", "check / plan (median)", "samples added (median)",
                    "cos and sin of the certified path (one thread) / plan (median)")]
    for r in results:
        lines.append(row(r["n"], r["m"], r["reps"], f"{r['plan'] * 1e3:.2f}", f"{r['check'] * 1e3:.2f}",
                         f"{r['reference'] * 1e3:.2f}", f"{r['ratio']:.2f}", f"{r['added']:.0f}", f"{r['floor']:.2f}"))
    return "\n".join(lines)


if __name__ == "__main__":
    run_bench(__doc__, run, table, CASES, QUICK, "reduced tables (fewer problems, a 1 s budget, checks up to n = 1000)")
