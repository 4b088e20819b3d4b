"""A linkage's motion as its users' controllers and limits name it (api.md, "Linkages"): the limits
of a timing by coordinate name, and the joints a timed export carries (a JointTrajectory, a motor
table), each a fixed combination of the path's coordinates:

- every input (a crank's angle, an actuator's length, a slider input's coordinate);
- every revolute joint between exactly two bodies (the ground counts as one, at angle 0): the
  angle of its second link (in the description's order) less its first's;
- every slider's coordinate along its slot.

A pin that joins three or more links has no single joint angle and is not exported (each link's
absolute angle stays in the path's coordinates), nor is a joint named like an input.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from planner.errors import OptionError

from .construct import Construction
from .sampling import angle_columns, coordinate_names

__all__ = ["limit_vector", "motion_joints"]


def _columns(construction: Construction) -> dict[str, int]:
    """Every name a limit may use for a coordinate: its own (`<link>.angle`, `<joint>.s`, an
    input's), a link's name for its angle and a slider's joint name for its coordinate."""
    names = coordinate_names(construction)
    out = {name: c for c, name in enumerate(names)}
    for c, name in enumerate(names):
        for suffix in (".angle", ".s"):
            if name.endswith(suffix) and c >= len(construction.linkage.inputs):
                out.setdefault(name[: -len(suffix)], c)
    return out


def limit_vector(construction: Construction, value: Any, field: str, scale: float) -> np.ndarray:
    """A velocity or acceleration limit `(c,)` per coordinate (radians and the drawing's lengths),
    from `value`: a number limits every angle (inputs and links; lengths stay unlimited unless
    named), a list gives one per coordinate, a map names coordinates (others unlimited). Angles
    given in the request's units are multiplied by `scale` (radians per unit)."""
    angles = angle_columns(construction)
    c = angles.size
    if isinstance(value, Mapping):
        names = _columns(construction)
        out = np.full(c, np.inf)
        for key, v in value.items():
            if key not in names:
                raise OptionError(f"`{field}` limits {key!r}, which is not a coordinate of this linkage: name an input, a "
                                  f"link or a slider ({', '.join(coordinate_names(construction))})", field)
            out[names[key]] = float(v)
    elif isinstance(value, (list, tuple)):
        if len(value) != c:
            raise OptionError(f"`{field}` gives {len(value)} limits, but the linkage has {c} coordinates "
                              f"({', '.join(coordinate_names(construction))})", field)
        out = np.asarray(value, dtype=float)
    else:
        out = np.where(angles, float(value), np.inf)
    if np.any(~(out > 0)):
        raise OptionError(f"`{field}` must be positive, got {value!r}", field)
    return np.where(angles, out * scale, out)


def motion_joints(construction: Construction) -> tuple[list[str], np.ndarray, np.ndarray]:
    """The exported joints: their names, the weights `(c, e)` that make their values from the
    coordinates, and which are angles `(e,)`."""
    L = construction.linkage
    names = coordinate_names(construction)
    col = {name: c for c, name in enumerate(names)}
    angles = angle_columns(construction)
    out: list[tuple[str, np.ndarray, bool]] = []
    for c, inp in enumerate(L.inputs):
        w = np.zeros(len(names))
        w[c] = 1.0
        out.append((inp.name, w, bool(angles[c])))
    inputs = {inp.name for inp in L.inputs}
    for j in L.joints:
        if j.slider or j.name in inputs:
            continue
        bodies = L.links_of(j.name)
        if j.ground:
            bodies = ["ground", *bodies]
        if len(bodies) != 2:
            continue
        w = np.zeros(len(names))
        first, second = bodies
        w[col[f"{second}.angle"]] += 1.0
        if first != "ground":
            w[col[f"{first}.angle"]] -= 1.0
        out.append((j.name, w, True))
    for j in L.joints:
        if j.slider and j.name not in inputs:
            w = np.zeros(len(names))
            w[col[f"{j.name}.s"]] = 1.0
            out.append((j.name, w, False))
    return [o[0] for o in out], np.column_stack([o[1] for o in out]), np.array([o[2] for o in out])
