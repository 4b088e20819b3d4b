"""A linkage's mobility: Grübler's count, checked by the rank of the constraint Jacobian at the
drawn assembly (linkages.md section 1), and the number of inputs it needs.

Each link is a body with pose `(x, y, theta)`; a pin shared by bodies (or fixed to the ground) is
2 rows per pair, a slider's slot 1 row; an actuator adds none (its length is what it drives).
Grübler's count is `3 x links - rows`; a Jacobian of lower rank has redundant constraints (a
parallelogram's extra link) and is refused, as is a number of inputs other than the mobility,
naming the joints that are left free.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from planner.mechanism.errors import MechanismError


class JointLinkage(Protocol):
    """What the count and the rank read of a linkage (`planner.linkages.model.JointLinkage`)."""

    @property
    def joints(self) -> Sequence[Any]: ...
    @property
    def links(self) -> Sequence[Any]: ...
    @property
    def inputs(self) -> Sequence[Any]: ...
    @property
    def drawn(self) -> np.ndarray: ...
    def index(self, name: str) -> int: ...
    def fixed(self, link: Any) -> list[str]: ...
    def links_of(self, joint: str) -> list[str]: ...

__all__ = ["check_mobility", "constraint_jacobian"]

#: Relative to the largest singular value: smaller ones count as zero in the rank.
RANK_RTOL = 1e-9


def _point_rows(linkage: JointLinkage, body: int, p: np.ndarray) -> np.ndarray:
    """d(world position of drawn point `p` on link `body`) / d(poses) at the drawn assembly `(2, 3N)`."""
    out = np.zeros((2, 3 * len(linkage.links)))
    if body < 0:
        return out
    ref = linkage.drawn[linkage.index(linkage.fixed(linkage.links[body])[0])]
    r = p - ref
    out[:, 3 * body:3 * body + 2] = np.eye(2)
    out[:, 3 * body + 2] = [-r[1], r[0]]
    return out


def _bodies(linkage: JointLinkage) -> dict[str, int]:
    return {lk.name: k for k, lk in enumerate(linkage.links)}


def constraint_jacobian(linkage: JointLinkage) -> np.ndarray:
    """The constraints' Jacobian `(rows, 3N)` in the links' poses at the drawn assembly."""
    bodies = _bodies(linkage)
    rows: list[np.ndarray] = []
    for joint in linkage.joints:
        on = [bodies[name] for name in linkage.links_of(joint.name)]
        if not on:  # a ground pin that only anchors an actuator
            continue
        first = _point_rows(linkage, on[0], joint.at)
        if joint.ground:
            rows.extend(_point_rows(linkage, b, joint.at) for b in on)
        else:
            rows.extend(_point_rows(linkage, b, joint.at) - first for b in on[1:])
        if joint.guide is not None:
            assert joint.axis is not None
            normal = np.array([-joint.axis[1], joint.axis[0]])
            guide = -1 if joint.guide == "ground" else bodies[joint.guide]
            rows.append((normal @ (first - _point_rows(linkage, guide, joint.at)))[None, :])
    return np.vstack(rows) if rows else np.zeros((0, 3 * len(linkage.links)))


def _input_row(linkage: JointLinkage, inp: Any) -> np.ndarray:
    bodies = _bodies(linkage)
    n3 = 3 * len(linkage.links)
    row = np.zeros(n3)
    if inp.kind == "crank":
        row[3 * bodies[inp.link] + 2] = 1.0
        if inp.against != "ground":
            row[3 * bodies[inp.against] + 2] -= 1.0
        return row
    if inp.kind == "slider":
        joint = linkage.joints[linkage.index(inp.joints[0])]
        guide = -1 if joint.guide == "ground" else bodies[joint.guide]
        on = bodies[linkage.links_of(joint.name)[0]]
        return joint.axis @ (_point_rows(linkage, on, joint.at) - _point_rows(linkage, guide, joint.at))
    a, b = (linkage.joints[linkage.index(j)] for j in inp.joints)
    u = (b.at - a.at) / np.hypot(*(b.at - a.at))
    ba = -1 if a.ground else bodies[linkage.links_of(a.name)[0]]
    bb = -1 if b.ground else bodies[linkage.links_of(b.name)[0]]
    return u @ (_point_rows(linkage, bb, b.at) - _point_rows(linkage, ba, a.at))


def _rank(J: np.ndarray) -> int:
    if J.size == 0:
        return 0
    s = np.linalg.svd(J, compute_uv=False)
    return int(np.sum(s > RANK_RTOL * max(s[0], 1.0)))


def check_mobility(linkage: JointLinkage) -> int:
    """The mobility; MechanismError for redundant constraints (the rank falls short of the count)
    or a number of inputs other than the mobility (naming the joints left free)."""
    J = constraint_jacobian(linkage)
    n3 = 3 * len(linkage.links)
    count = n3 - J.shape[0]
    rank = _rank(J)
    mobility = n3 - rank
    if mobility != count:
        raise MechanismError(f"`mechanism.links`: the constraints are redundant at the drawn assembly (Grübler's count "
                             f"gives mobility {count}, the constraint Jacobian's rank {rank} of {J.shape[0]} rows gives "
                             f"{mobility}): remove the links that repeat a constraint (such as a parallelogram's extra "
                             "link)", "mechanism.links")
    if mobility < 1:
        raise MechanismError(f"`mechanism`: the linkage is a structure (mobility {mobility}): nothing can move",
                             "mechanism.links")
    inputs = linkage.inputs
    if len(inputs) != mobility:
        free = _free_joints(linkage, J)
        extra = "" if len(inputs) > mobility else f"; with these inputs the joints {free} are left free"
        raise MechanismError(f"`mechanism.inputs`: the linkage has mobility {mobility} and needs {mobility} input"
                             f"{'s' if mobility != 1 else ''}, got {len(inputs)}{extra}", "mechanism.inputs")
    full = np.vstack([J, *(_input_row(linkage, inp)[None, :] for inp in inputs)])
    if _rank(full) < n3:
        free = _free_joints(linkage, J)
        raise MechanismError(f"`mechanism.inputs`: the inputs {[i.name for i in inputs]} do not fix the linkage at its "
                             f"drawn assembly; the joints {free} are left free (links drawn in line, at a dead point, "
                             "or inputs that repeat a constraint): draw it off the toggle or drive other joints",
                             "mechanism.inputs")
    return mobility


def _free_joints(linkage: JointLinkage, J: np.ndarray) -> list[str]:
    """The joints that can still move with the inputs held (the null space of the constraints and
    the input rows)."""
    rows = [J, *(_input_row(linkage, inp)[None, :] for inp in linkage.inputs)]
    A = np.vstack(rows)
    _, s, vt = np.linalg.svd(A)
    rank = int(np.sum(s > RANK_RTOL * max(s[0] if s.size else 1.0, 1.0)))
    null = vt[rank:]
    bodies = _bodies(linkage)
    free = []
    for joint in linkage.joints:
        on = linkage.links_of(joint.name)
        if joint.ground or not on:
            continue
        moves = _point_rows(linkage, bodies[on[0]], joint.at) @ null.T
        if np.abs(moves).max(initial=0.0) > 1e-9:
            free.append(joint.name)
    return free
