"""Canonical example problems: the paper's Fig. 1 six-bars, and four-bars of both Grashof kinds.

Fig. 1 shows two six-bars with the same base and slightly different lengths, start bold and
goal thin; only one of the two problems has a solution. The paper gives no numbers, so these
are ours: `connected` has L2 + L3 = 0.49 of the total (C-space connected, a path exists);
`two_components` has L2 + L3 = 0.51 (three long links), and its goal, the mirror image of the
start across the base line, lies in the other component (no path).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .errors import OptionError
from .random import Problem, random_problem

__all__ = ["PRESETS", "fig1_six_bars", "grashof_four_bar", "non_grashof_four_bar", "preset"]

_FIG1 = {
    "connected": (
        [0.26, 0.24, 0.25, 0.09, 0.08, 0.08],
        [0.0, 2.4809394702128604, -0.971275573901685, 2.6764920690272733, -2.6881930308587734, 2.403918741668406],
    ),
    "two_components": (
        [0.26, 0.26, 0.25, 0.08, 0.08, 0.07],
        [0.0, 2.5269398410994928, -0.9230837630006004, 2.707373719470001, -2.743925214383104, 2.4101441064316322],
    ),
}


def fig1_six_bars() -> dict[str, Problem]:
    """The two Fig. 1 problems, keyed "connected" (has a path) and "two_components" (has none).

    Goal is the start mirrored across the base line (link 0 along +x): `goal = -start`.
    """
    out = {}
    for name, (lengths, start) in _FIG1.items():
        s = np.array(start)
        out[name] = Problem(np.array(lengths), s, -s, f"fig1_{name}")
    return out


def grashof_four_bar() -> Problem:
    """A Grashof four-bar (L1 + L4 < L2 + L3: two circles); start and goal in one circle."""
    lengths = np.array([0.4, 0.2, 0.35, 0.3])
    return Problem(lengths, _four_bar_config(lengths, 0.3, +1), _four_bar_config(lengths, 2.5, +1), "grashof")


def non_grashof_four_bar() -> Problem:
    """A non-Grashof four-bar (L1 + L4 > L2 + L3: one circle), elbow up to elbow down."""
    lengths = np.array([0.6, 0.25, 0.45, 0.35])
    return Problem(lengths, _four_bar_config(lengths, 1.5, +1), _four_bar_config(lengths, 1.5, -1),
                   "non_grashof")


def _four_bar_config(lengths: np.ndarray, crank: float, elbow: int) -> np.ndarray:
    """Closed four-bar: base along +x, link 1 at angle `crank`, links 2 and 3 by inverse
    kinematics with the given elbow sign."""
    l0, l1, l2, l3 = lengths
    p1 = np.array([l0, 0.0])
    p2 = p1 + l1 * np.array([np.cos(crank), np.sin(crank)])
    gap = -p2  # from p2 back to the base joint, spanned by links 2 and 3
    dist = float(np.hypot(*gap))
    cos_b = (dist**2 + l2**2 - l3**2) / (2 * dist * l2)
    if not -1.0 <= cos_b <= 1.0:
        raise ValueError(f"crank angle {crank} is not reachable for lengths {lengths}")
    t2 = np.arctan2(gap[1], gap[0]) - elbow * np.arccos(cos_b)
    p3 = p2 + l2 * np.array([np.cos(t2), np.sin(t2)])
    t3 = np.arctan2(-p3[1], -p3[0])
    return np.array([0.0, crank, t2, t3])


_PRESETS: dict[str, tuple[str, Callable[[], Problem]]] = {
    "fig1_connected": ("Fig. 1 six-bar with a path: L2 + L3 = 0.49 of the total, C-space connected",
                       lambda: fig1_six_bars()["connected"]),
    "fig1_two_components": ("Fig. 1 six-bar without a path: three long links, goal in the other component",
                            lambda: fig1_six_bars()["two_components"]),
    "grashof": ("Grashof four-bar: two circles of configurations, start and goal on one", grashof_four_bar),
    "non_grashof": ("non-Grashof four-bar: one circle, elbow up to elbow down", non_grashof_four_bar),
    "twenty_bar": ("20-bar with lengths uniform in [0.1, 1] (connected; seed 20)",
                   lambda: random_problem(20, "connected", np.random.default_rng(20))),
    "fifty_bar_three_long": ("50-bar with three long links, start and goal in one component (torus move; seed 1)",
                             lambda: random_problem(50, "three_long", np.random.default_rng(1))),
}

#: preset name -> what it shows (the viewer's menu; `preset(name)` gives the problem)
PRESETS: dict[str, str] = {name: description for name, (description, _) in _PRESETS.items()}


def preset(name: str) -> Problem:
    """The problem of preset `name` (a key of `PRESETS`); the random ones are seeded."""
    if name not in _PRESETS:
        raise OptionError(f"`name` must be one of {tuple(PRESETS)}, got {name!r}", "name")
    return _PRESETS[name][1]()
