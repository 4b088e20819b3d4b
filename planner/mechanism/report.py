"""The designer's report of a single loop's motion: how far it stays from a singular
configuration (`singularity_distance`) and, for a four-bar, its transmission angle and the dead
points between samples too (`four_bar_report`, `dead_points`)."""

from __future__ import annotations

import numpy as np

from planner._blocks import BLOCK, for_blocks
from planner.core import kernels
from planner.loop import Linkage

from .errors import MechanismError
from .pivots import MAX_VIOLATIONS, Mechanism, wrap_joint

__all__ = ["DEAD_POINT_TOL", "dead_points", "four_bar_report", "singularity_distance", "singularity_distance_reference"]


def singularity_distance(linkage: Linkage, path: object) -> np.ndarray:
    """`(K,)` in [0, 1]: `sqrt(det(J J^T)) / (W / 2)` of the closure Jacobian `J (2, n-1)` at each
    sample (`W = sum of l_i^2`, base excluded): 0 exactly at a singular configuration (all moving
    links parallel), 1 at the best conditioned. `det(J J^T)` is `(W^2 - |sum_i l_i^2 e^(2 i
    theta_i)|^2) / 4`. The compiled core's `singularity_rows`, in row blocks on the planner's
    threads; `singularity_distance_reference` is its numpy twin."""
    th = np.asarray(path, dtype=float)
    th = th[None] if th.ndim == 1 else th
    core = kernels()
    if core is None or th.ndim != 2 or th.shape[1] != linkage.n:
        return singularity_distance_reference(linkage, th)
    out = np.empty(th.shape[0])
    for_blocks(th.shape[0], th.shape[1], lambda lo, hi: core.singularity_rows(th[lo:hi], linkage.lengths, out[lo:hi]))
    return out


def _distance(p: np.ndarray, q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """`singularity_distance` of the doubled angles' sums `p, q (K,)` with weights `w (n-1,)`."""
    ratio = p * p
    ratio += q * q
    ratio /= float(w.sum()) ** 2
    np.subtract(1.0, ratio, out=ratio)
    return np.sqrt(np.clip(ratio, 0.0, 1.0, out=ratio), out=ratio)


def singularity_distance_reference(linkage: Linkage, path: object) -> np.ndarray:
    """`singularity_distance` in numpy (the compiled core's twin)."""
    th = np.asarray(path, dtype=float)
    th = th[None] if th.ndim == 1 else th
    w = linkage.lengths[1:] ** 2
    rows, width = th.shape[0], th.shape[1] - 1
    if rows * width <= BLOCK:  # one block: as few numpy calls as can be
        twice = th[:, 1:] * 2.0
        p, q = np.cos(twice) @ w, np.sin(twice) @ w
    else:
        p, q = np.empty(rows), np.empty(rows)

        def block(lo: int, hi: int) -> None:  # row blocks on the planner's threads, as closure_residual
            buf = np.multiply(th[lo:hi, 1:], 2.0)
            twice = buf.copy()
            np.cos(twice, out=buf)
            np.einsum("kn,n->k", buf, w, out=p[lo:hi])
            np.sin(twice, out=buf)
            np.einsum("kn,n->k", buf, w, out=q[lo:hi])

        for_blocks(rows, width, block)
    return _distance(p, q, w)


#: Radians: a sample whose transmission angle comes this close to 0 or pi and turns back (a
#: rocker's extreme) is a dead point too, though the angle does not cross.
DEAD_POINT_TOL = 1e-3


def dead_points(transmission: np.ndarray) -> list[dict]:
    """The dead points of a motion whose joint between coupler and output takes the angles
    `transmission (K,)` (radians, continuous from sample to sample): where that joint crosses a
    multiple of pi (coupler and output collinear, the transmission angle 0 or pi), located by
    linear interpolation between the two samples around the crossing, and samples where it comes
    within `DEAD_POINT_TOL` of one and turns back. Each is `{"between": [k, k + 1], "fraction":
    t, "sample": the nearer of the two, "transmission_angle": 0 or pi}`, in order along the
    motion, the first `MAX_VIOLATIONS`."""
    q = np.unwrap(np.asarray(transmission, dtype=float))
    turns = np.floor(q / np.pi)
    out: list[dict] = []
    located: list[float] = []
    for k in np.flatnonzero(turns[1:] != turns[:-1]).tolist():
        level = np.pi * max(turns[k], turns[k + 1])  # steps are well below pi: one multiple crossed
        t = float(np.clip((level - q[k]) / (q[k + 1] - q[k]), 0.0, 1.0))
        if located and abs(k + t - located[-1]) < 1e-12:
            continue  # a sample exactly at the multiple ends one interval and starts the next
        located.append(k + t)
        mu = 0.0 if int(round(level / np.pi)) % 2 else float(np.pi)  # q = pi (mod 2 pi): mu = 0
        out.append({"between": [k, k + 1], "fraction": t, "sample": k + int(t > 0.5), "transmission_angle": mu})
    near = np.abs(q - np.pi * np.round(q / np.pi)) < DEAD_POINT_TOL
    for run in np.split(np.flatnonzero(near), np.flatnonzero(np.diff(np.flatnonzero(near)) > 1) + 1):
        if run.size == 0 or any(run[0] - 1 <= x <= run[-1] + 1 for x in located):
            continue
        k = int(run[np.argmin(np.abs(q[run] - np.pi * np.round(q[run] / np.pi)))])
        mu = 0.0 if int(round(q[k] / np.pi)) % 2 else float(np.pi)
        located.append(float(k))
        out.append({"between": [k, k], "fraction": 0.0, "sample": k, "transmission_angle": mu})
    order = np.argsort([d["between"][0] + d["fraction"] for d in out], kind="stable")
    return [out[i] for i in order[:MAX_VIOLATIONS]]


def four_bar_report(mech: Mechanism, path: object, input_joint: int = 1) -> dict:
    """For a four-bar driven at ground joint `input_joint` (1: link 1 is the input and link 3 the
    output; 0: link 3 the input, link 1 the output; link 2 is the coupler): the transmission
    angle's range, the interior angle between coupler and output (radians; 90 degrees transmits
    best), and the dead points (`dead_points`: coupler and output collinear, the input cannot
    drive the output there), found between samples too."""
    if mech.n != 4 or input_joint not in (0, 1):
        raise MechanismError("the four-bar report needs 4 links and the input at ground joint 0 or 1", "joints")
    q = np.atleast_2d(mech.joint_angles(path))
    at = 3 if input_joint == 1 else 2  # the joint between coupler and output
    mu = np.pi - np.abs(wrap_joint(q[:, at]))
    return {"input_joint": mech.joint_names[input_joint], "transmission_joint": mech.joint_names[at],
            "transmission_angle_min": float(mu.min()), "transmission_angle_max": float(mu.max()),
            "dead_points": dead_points(q[:, at])}
