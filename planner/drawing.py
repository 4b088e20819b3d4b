"""Pictures of linkages and motions (matplotlib, Agg), shared by the service's /v1/plot and the
benchmarks' figures: the linkage at a configuration (as in the paper's Fig. 1, long links
highlighted), joint-angle trajectories with the ends of moves marked (as in Figs. 9 and 10),
and the service's start/goal/trajectory figure. Nothing here plans or refines: callers pass
the results. Figures are plain `matplotlib.figure.Figure` objects (no pyplot, no global state,
no display backend). Import this module explicitly (`planner` does not, so it never loads
matplotlib).
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from planner.loop.complete import PlanResult
from planner.loop.geometry import joint_angles
from planner.loop.linkage import Linkage
from planner.obstacles.model import Obstacles

__all__ = ["draw_joint_angles", "draw_linkage", "draw_obstacles", "figure_bytes", "problem_figure", "save"]


def draw_linkage(ax: Axes, linkage: Linkage, theta: object, *, long_links: Sequence[int] = (),
                 long_colour: str = "C3", **style) -> None:
    """Joints and links of configuration `theta (n,)`; the base (link 0) drawn thicker, the
    links in `long_links` over-drawn in `long_colour`. `style` goes to `ax.plot`."""
    pts = linkage.joint_positions(theta)
    ax.plot(pts[:, 0], pts[:, 1], "-o", markersize=3, **style)
    ax.plot(pts[:2, 0], pts[:2, 1], "-", color="black", linewidth=style.get("linewidth", 1) + 3)
    for j in long_links:
        ax.plot(pts[j:j + 2, 0], pts[j:j + 2, 1], color=long_colour, linewidth=3.5)


def draw_obstacles(ax: Axes, obstacles: Obstacles, colour: str = "0.45") -> None:
    """Points (crosses), discs and convex polygons, filled, each labelled with its name."""
    from matplotlib.patches import Circle, Polygon

    for o in obstacles.items:
        if o.kind == "polygon":
            ax.add_patch(Polygon(o.vertices, closed=True, color=colour, alpha=0.5))
        elif o.kind == "disc":
            ax.add_patch(Circle(tuple(o.vertices[0]), o.radius, color=colour, alpha=0.5))
        else:
            ax.plot(*o.vertices[0], "x", color=colour)
        ax.annotate(o.name, tuple(o.anchor), fontsize=7, color="0.25", ha="center")


def draw_joint_angles(ax: Axes, path: object, *, move_ends: Sequence[int] = (), x: object = None,
                      goal_marks: bool = False, **style) -> None:
    """Joint angles of `path (K, n)` against `x (K,)` (default: the sample index), with dotted
    vertical lines at the samples `move_ends` and, if `goal_marks`, circles at the last
    sample's values. `style` goes to `ax.plot`."""
    q = joint_angles(path)
    xs = np.arange(q.shape[0]) if x is None else np.asarray(x, dtype=float)
    ax.plot(xs, q, **style)
    for end in move_ends:
        ax.axvline(end, color="gray", linestyle=":", linewidth=1)
    if goal_marks:
        ax.plot(np.full(q.shape[1], xs[-1]), q[-1], "o", fillstyle="none", color="black")


def problem_figure(linkage: Linkage, start: object, goal: object, planned: PlanResult,
                   refined_path: np.ndarray | None = None, refined_status: str = "",
                   obstacles: Obstacles | None = None) -> Figure:
    """The linkage at start (bold) and goal (thin) with the planner's verdict, among `obstacles`
    (the planner's frame) when given; with a path, its joint angles (move ends dotted) and, when
    given, the refined ones (dashed)."""
    fig = Figure(figsize=(12 if planned.exists else 6, 5))
    axes = fig.subplots(1, 2 if planned.exists else 1, squeeze=False)
    ax = axes[0, 0]
    if obstacles is not None:
        draw_obstacles(ax, obstacles)
    draw_linkage(ax, linkage, start, color="C0", linewidth=2.5, label="start")
    draw_linkage(ax, linkage, goal, color="C1", linewidth=1.0, label="goal")
    ax.set_aspect("equal")
    ax.legend(loc="best")
    verdict = "a path exists" if planned.exists else "no path" if planned.exists is False else "no path found"
    if planned.clearance is not None and np.isfinite(planned.clearance.min):
        verdict += f", clearance {planned.clearance.min:.3g}"
    ax.set_title(f"{planned.topology.kind}: {verdict}", fontsize=10)
    if planned.path is None:
        ax.text(0.02, 0.02, (planned.reason or "")[:90] + "...", transform=ax.transAxes, fontsize=7)
        return fig
    ax = axes[0, 1]
    last = planned.path.shape[0] - 1
    draw_joint_angles(ax, planned.path, move_ends=[m.end for m in planned.moves[:-1]], goal_marks=True, linewidth=1)
    if refined_path is not None:
        draw_joint_angles(ax, refined_path, x=np.linspace(0, last, refined_path.shape[0]), linestyle="--", linewidth=1)
        ax.set_title(f"joint angles: planned (solid, move ends dotted), refined ({refined_status}, dashed)", fontsize=9)
    else:
        ax.set_title("joint angles along the planned path (move ends dotted)", fontsize=9)
    ax.set_xlabel("sample")
    ax.set_ylabel("joint angle (rad)")
    return fig


def figure_bytes(fig: Figure, image: str = "png", dpi: int = 100) -> bytes:
    """The figure as `image` bytes (a matplotlib format: "png", "svg", ...)."""
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format=image, dpi=dpi)
    return buf.getvalue()


def save(fig: Figure, path: Path, dpi: int = 110) -> Path:
    """Write the figure to `path` (format from its suffix) and return the path."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    return path
