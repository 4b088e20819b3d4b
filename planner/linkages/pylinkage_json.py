"""pylinkage's mechanism JSON (`pylinkage.mechanism.serialization.mechanism_to_dict`) read as it is
(api.md, "Linkages": `{"pylinkage": {...}}`): its joints (`ground`, `revolute`, `prismatic` on a
fixed line through `line_point` along `axis`) and links (`ground`, `driver`, `arc_driver`, `link`),
as nbar's description (joints with drawn positions, links, crank inputs)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from planner.mechanism.errors import MechanismError

__all__ = ["from_pylinkage"]

FIELD = "mechanism.pylinkage"


def from_pylinkage(data: Mapping[str, Any]) -> dict:
    """nbar's linkage description of pylinkage's mechanism dict `data` (angles in radians, as
    pylinkage's). MechanismError for what nbar cannot read (a tracker joint, an unplaced joint)."""
    if not isinstance(data, Mapping) or not isinstance(data.get("joints"), list) or not isinstance(data.get("links"), list):
        raise MechanismError("`mechanism.pylinkage` must be pylinkage's mechanism dict, with `joints` and `links` lists",
                             FIELD)
    grounded = {j for lk in data["links"] if lk.get("type") == "ground" for j in lk.get("joints", [])}
    grounded |= {lk.get("motor_joint") for lk in data["links"] if lk.get("type") in ("driver", "arc_driver")}
    joints = []
    for k, j in enumerate(data["joints"]):
        jid, kind, pos = j.get("id"), j.get("type", "revolute"), j.get("position")
        field = f"{FIELD}.joints[{k}]"
        if pos is None or len(pos) != 2 or any(v is None for v in pos):
            raise MechanismError(f"`{field}`: joint {jid!r} has no position (build the mechanism in pylinkage before "
                                 "saving it, so every joint is placed)", field)
        out: dict[str, Any] = {"name": str(jid), "at": [float(pos[0]), float(pos[1])]}
        if kind == "ground" or jid in grounded:
            out["ground"] = True
        elif kind == "prismatic":
            axis = j.get("axis", [1.0, 0.0])
            line = np.asarray(j.get("line_point", [0.0, 0.0]), dtype=float)
            off = np.asarray(pos, dtype=float) - line
            a = np.asarray(axis, dtype=float)
            if abs(float(a[0] * off[1] - a[1] * off[0])) > 1e-6 * max(1.0, float(np.hypot(*off))) * max(float(np.hypot(*a)), 1e-300):
                raise MechanismError(f"`{field}`: prismatic joint {jid!r} is not on its line (through {line.tolist()} "
                                     f"along {list(axis)}): the drawing does not close", field)
            out["slider"] = {"guide": "ground", "axis": [float(axis[0]), float(axis[1])]}
        elif kind != "revolute":
            raise MechanismError(f"`{field}`: pylinkage joint type {kind!r} ({jid!r}) is not one nbar reads (ground, "
                                 "revolute, prismatic)", field)
        joints.append(out)
    links, inputs = [], []
    for k, lk in enumerate(data["links"]):
        kind, lid, members = lk.get("type", "link"), str(lk.get("id")), [str(m) for m in lk.get("joints", [])]
        if kind == "ground":
            continue
        links.append({"name": lid, "joints": members})
        if kind in ("driver", "arc_driver"):
            motor = lk.get("motor_joint") or (members[0] if members else None)
            if motor is None:
                raise MechanismError(f"`{FIELD}.links[{k}]`: driver {lid!r} has no motor joint", f"{FIELD}.links[{k}]")
            inputs.append({"name": lid, "crank": lid, "at": str(motor)})
    out = {"joints": joints, "links": links, "inputs": inputs}
    limits = {lk["id"]: [float(lk.get("arc_start", 0.0)), float(lk.get("arc_end", np.pi))]
              for lk in data["links"] if lk.get("type") == "arc_driver"}
    if limits:
        out["joint_limits"] = limits
    return out
