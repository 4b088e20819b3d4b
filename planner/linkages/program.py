"""A linkage's constructions compiled into the flat program the compiled core evaluates
(`planner._core.linkage_positions`): per step a kind, its integer operands and its constants, in
arrays `(S,)`, `(S, INTS)`, `(S, REALS)`. The numbers and layouts below are the core's.

Layouts (`n`: operands, `c`: constants; a slot's line is `link?, a, b` in `n` and its point's and
direction's local coordinates `q0, q1, e0, e1` in `c`, or on the ground `0, -, -` and the point and
direction themselves):

| kind | n | c |
|---|---|---|
| GROUND | point | x, y |
| RIGID | point, a, b | lambda, mu |
| CRANK | point, pivot, input, frame a or -1, frame b | radius, the frame's drawn length |
| SLIDER | point, input, line | line |
| TRANSLATE | point, slider, line | ell, line |
| PP | point, track line, 0 and the slot's line, or 1 and the pin | track line, alpha, beta, slot line or gamma, delta |
| RRR | point, a, b, sign, input or -1 | a's length (unused with an input), b's length |
| RRP | point, a, sign, line | a's length, line |
| RPR | point, pivot, slider, sign | offset, ell |
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["INTS", "KINDS", "REALS", "compile_steps"]

KINDS = {"ground": 0, "rigid": 1, "crank": 2, "slider": 3, "translate": 4, "pp": 5, "rrr": 6, "rrp": 7, "rpr": 8}
INTS = 8
REALS = 10


def _line(consts: tuple, uses: tuple[int, ...]) -> tuple[list[int], list[float]]:
    kind, q, e = consts
    if kind == "ground":
        return [0, -1, -1], [float(q[0]), float(q[1]), float(e[0]), float(e[1])]
    return [1, int(uses[0]), int(uses[1])], [float(q[0]), float(q[1]), float(e[0]), float(e[1])]


def _operands(step: Any, drawn: np.ndarray) -> tuple[list[int], list[float]]:
    k, u, c, place = step.kind, step.uses, step.consts, step.places[0]
    if k == "ground":
        return [place], [float(drawn[place, 0]), float(drawn[place, 1])]
    if k == "rigid":
        return [place, u[0], u[1]], [float(c[0]), float(c[1])]
    if k == "crank":
        frame = [u[1], u[2]] if len(u) == 3 else [-1, -1]
        return [place, u[0], step.input, *frame], [float(c[0]), float(c[1])]
    if k == "slider":
        n, r = _line(c, u)
        return [place, step.input, *n], r
    if k == "translate":
        n, r = _line(c[1], u[1:])
        return [place, u[0], *n], [float(c[0]), *r]
    if k == "pp":
        line_d, count, along, second = c
        n, r = _line(line_d, u[:count])
        if second[0] == "line":
            n2, r2 = _line(second[1], u[count:])
            return [place, *n, 0, *n2], [*r, float(along[0]), float(along[1]), *r2]
        return [place, *n, 1, u[count]], [*r, float(along[0]), float(along[1]), float(second[1][0]), float(second[1][1])]
    if k == "rrr":
        return [place, u[0], u[1], step.sign, step.input], [float(c[0]), float(c[1])]
    if k == "rrp":
        n, r = _line(c[1], u[1:])
        return [place, u[0], step.sign, *n], [float(c[0]), *r]
    return [place, u[0], u[1], step.sign], [float(c[0]), float(c[1])]  # rpr


def compile_steps(steps: list, drawn: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The program of `steps` (`Construction.steps`; ground pins at `drawn` `(P, 2)`): kinds
    `(S,)` int32, operands `(S, INTS)` int32 (-1 where unused), constants `(S, REALS)` float64."""
    S = len(steps)
    kinds = np.empty(S, dtype=np.int32)
    ints = np.full((S, INTS), -1, dtype=np.int32)
    reals = np.zeros((S, REALS))
    for i, step in enumerate(steps):
        kinds[i] = KINDS[step.kind]
        n, r = _operands(step, drawn)
        ints[i, :len(n)] = n
        reals[i, :len(r)] = r
    return kinds, ints, reals
