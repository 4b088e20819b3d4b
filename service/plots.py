"""Pictures (matplotlib, Agg): the linkage at start (bold) and goal (thin) as in the paper's
Fig. 1, and joint-angle trajectories with the ends of moves marked, as in Figs. 9 and 10."""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import planner  # noqa: E402
import refine  # noqa: E402

MEDIA = {"png": "image/png", "svg": "image/svg+xml"}


def draw_linkage(ax, lengths: np.ndarray, theta: np.ndarray, **style) -> None:
    """Joints and links of configuration `theta (n,)`; the base (link 0) drawn thicker."""
    pts = np.vstack([[0.0, 0.0], np.cumsum(lengths[:, None] * np.stack([np.cos(theta), np.sin(theta)], 1), 0)])
    ax.plot(pts[:, 0], pts[:, 1], "-o", markersize=3, **style)
    ax.plot(pts[:2, 0], pts[:2, 1], "-", color="black", linewidth=style.get("linewidth", 1) + 3)


def plot_problem(body: dict, image: str = "png") -> tuple[bytes, str]:
    lengths = np.asarray(body["lengths"], dtype=float)
    res = planner.plan(lengths, body["start"], body["goal"], max_step=body.get("max_step", 0.05),
                       strategy=body.get("strategy", "fast"))
    refined = None
    if res.exists and body.get("refine"):
        refined = refine.refine(lengths, res.path, max_step=body.get("max_step", 0.05))
    fig, axes = plt.subplots(1, 2 if res.exists else 1, figsize=(12 if res.exists else 6, 5), squeeze=False)
    ax = axes[0, 0]
    draw_linkage(ax, lengths, np.asarray(body["start"], dtype=float), color="C0", linewidth=2.5, label="start")
    draw_linkage(ax, lengths, np.asarray(body["goal"], dtype=float), color="C1", linewidth=1.0, label="goal")
    ax.set_aspect("equal")
    ax.legend(loc="best")
    ax.set_title(f"{res.topology.kind}: " + ("a path exists" if res.exists else "no path"), fontsize=10)
    if not res.exists:
        ax.text(0.02, 0.02, res.reason[:90] + "...", transform=ax.transAxes, fontsize=7)
    else:
        ax = axes[0, 1]
        q = refine.joint_angles(res.path)
        ax.plot(np.arange(q.shape[0]), q, linewidth=1)
        for move in res.moves[:-1]:
            ax.axvline(move.end, color="gray", linestyle=":", linewidth=1)
        ax.plot(np.full(q.shape[1], q.shape[0] - 1), q[-1], "o", fillstyle="none", color="black")
        if refined is not None:
            r = refine.joint_angles(refined.path)
            ax.plot(np.linspace(0, q.shape[0] - 1, r.shape[0]), r, "--", linewidth=1)
            ax.set_title(f"joint angles: planned (solid, move ends dotted), refined ({refined.status}, dashed)", fontsize=9)
        else:
            ax.set_title("joint angles along the planned path (move ends dotted)", fontsize=9)
        ax.set_xlabel("sample")
        ax.set_ylabel("joint angle (rad)")
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format=image, dpi=100)
    plt.close(fig)
    return buf.getvalue(), MEDIA[image]
