"""Figures of the paper, reproduced into docs/figures/ (PNG):

- fig1_six_bars.png: two six-bars with the same base and slightly different lengths, start bold
  and goal thin; one has a path and one does not, and the figure says which and why.
- fig5_components.png: a three-long-link linkage in configurations of different components.
- fig8_10_local_vs_complete.png: a problem the local method fails; its joint-angle trajectories
  missing the goal targets (circles); the complete planner's, with the ends of moves marked; and
  the refined trajectory on the same axes.
Run: `python -m bench.figures [--out docs/figures]`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

import planner
import refine
from planner.drawing import draw_joint_angles, draw_linkage, save
from planner.examples import fig1_six_bars
from planner.loop.local import local_plan
from planner.random import Problem, random_configuration, random_problem


def fig1(out: Path) -> Path:
    fig = Figure(figsize=(11, 4.5))
    axes = fig.subplots(1, 2)
    for ax, (_name, p) in zip(axes, fig1_six_bars().items(), strict=False):
        res = planner.plan(p.lengths, p.start, p.goal)
        linkage = planner.Linkage(p.lengths)
        draw_linkage(ax, linkage, p.start, color="C0", linewidth=2.5, label="start")
        draw_linkage(ax, linkage, p.goal, color="C1", linewidth=1.0, label="goal")
        lengths = ", ".join(f"{x:.2f}" for x in p.lengths)
        verdict = "a path exists" if res.exists else "NO PATH: start and goal in different components"
        ax.set_title(f"lengths ({lengths})\n{res.topology.kind}: {verdict}", fontsize=9)
        ax.set_aspect("equal")
        ax.legend(loc="lower right", fontsize=8)
    fig.suptitle("Fig. 1 analogue: two similar six-bars, same base; only one problem has a solution", fontsize=10)
    return save(fig, out / "fig1_six_bars.png")


def fig5(out: Path) -> Path:
    rng = np.random.default_rng(5)
    shorts = rng.uniform(0.5, 1.0, 9)
    lengths = rng.permutation(np.concatenate([[0.27, 0.26, 0.25], 0.22 * shorts / shorts.sum()]))
    while True:  # L2 + L3 = 0.51: three long links and visible short ones
        start, goal = (random_configuration(lengths, rng) for _ in range(2))
        if planner.component(lengths, start) != planner.component(lengths, goal):
            break
    p = Problem(lengths, start, goal, "fig5")
    linkage = planner.Linkage(p.lengths)
    topo = linkage.topology
    fig = Figure(figsize=(11, 4.5))
    axes = fig.subplots(1, 2)
    for ax, theta, label in zip(axes, (p.start, p.goal), ("start", "goal"), strict=False):
        draw_linkage(ax, linkage, theta, long_links=topo.long_links, color="C0", linewidth=1.2)
        ax.set_title(f"{label}: component {planner.component(p.lengths, theta):+d} (long links {list(topo.long_links)} in red)", fontsize=9)
        ax.set_aspect("equal")
    fig.suptitle("Fig. 5 analogue: three long links, two components; the long links cannot pass from one orientation "
                 "to the other", fontsize=10)
    return save(fig, out / "fig5_components.png")


def fig8_10(out: Path) -> Path:
    rng = np.random.default_rng(8)
    while True:
        p = random_problem(6, "connected", rng)
        local = local_plan(p.lengths, p.start, p.goal)
        if not local.success and local.goal_error > 0.5:  # stalled far from the goal
            break
    res = planner.plan(p.lengths, p.start, p.goal, strategy="paper")
    fine = refine.refine(p.lengths, res.path)
    goal_q = planner.joint_angles(p.start + planner.wrap(p.goal - p.start))
    fig = Figure(figsize=(15, 4.5))
    axes = fig.subplots(1, 3)
    draw_joint_angles(axes[0], local.path)
    axes[0].plot(np.full(goal_q.size, len(local.path) - 1), goal_q, "o", fillstyle="none", color="black")
    axes[0].set_title(f"local method: stops after {local.iterations} steps, goal error {local.goal_error:.2f} rad", fontsize=9)
    last = res.path.shape[0] - 1
    for ax in axes[1:]:
        draw_joint_angles(ax, res.path, move_ends=[m.end for m in res.moves[:-1]], goal_marks=True, linewidth=1.2)
    axes[1].set_title(f"complete planner: {len(res.moves)} moves ({', '.join(m.kind for m in res.moves)})", fontsize=9)
    draw_joint_angles(axes[2], fine.path, x=np.linspace(0, last, fine.path.shape[0]), color="k", linestyle="--",
                      linewidth=1)
    axes[2].set_title(f"refined ({fine.status}, dashed) on the planned path; kink {fine.metrics['max_kink_before']:.2f} -> "
                      f"{fine.metrics['max_kink_after']:.2f} rad", fontsize=9)
    for ax, label in zip(axes, ("step", "sample", "sample"), strict=False):
        ax.set_xlabel(label)
    axes[0].set_ylabel("joint angle (rad); circles: goal")
    fig.suptitle("Figs. 8-10 analogue: the local method misses the goal; the complete planner reaches it (move ends dotted); "
                 "refinement removes the kinks", fontsize=10)
    return save(fig, out / "fig8_10_local_vs_complete.png")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="docs/figures")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for make in (fig1, fig5, fig8_10):
        print(f"wrote {make(out)}")


if __name__ == "__main__":
    main()
