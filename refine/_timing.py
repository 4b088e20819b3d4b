"""Timing of a path: TOPP-RA under joint velocity and acceleration limits and, with the chain's
inverse dynamics, torque limits of the actuated joints, at rest at both ends; without limits, a
unit-duration parameterisation by arc length.

TOPP-RA runs in the compiled core (`planner._core.topp_ra`: each stage's constraints projected
exactly onto the squared path speed); toppra, as its users call it (`parameterize_reference`), is
its reference. Both discretise by interpolation: a stage's constant path acceleration keeps every
limit at both its gridpoints.

The torque constraint is the second-order form `a(s) sdd + b(s) sd^2 + c(s)` within the bounds,
its coefficients computed for every gridpoint at once by three calls of the closed chain's inverse
dynamics (`planner.dynamics`), which is linear in the accelerations and quadratic in the rates:
`c = tau(q, 0, 0)`, `a = tau(q, 0, q') - c`, `b = tau(q, q', q'') - c`.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from planner import joint_angles
from planner.core import kernels

from ._paths import arc_length, arc_parameter

logging.getLogger("toppra").setLevel(logging.WARNING)
#: An unlimited joint's bound, relative to the largest finite one.
UNLIMITED = 1e6
#: toppra's cost (the reference), measured (six-bar to 1000 links, 240 to 1,800 samples): about
#: 10 ms, 45 us per sample and 2.3 us per sample and joint, and 1 s to import toppra the first
#: time. The estimate is about 1.3 times that.
TOPP_SECONDS_FIXED = 0.01
TOPP_SECONDS_PER_SAMPLE = 6e-5
TOPP_SECONDS_PER_ENTRY = 3e-6
TOPP_IMPORT_SECONDS = 1.5
#: The compiled core's, on the safe side in the same way (`bench.linkage_motion`).
CORE_SECONDS_FIXED = 0.001
CORE_SECONDS_PER_SAMPLE = 2e-6
CORE_SECONDS_PER_ENTRY = 1e-6
#: The largest path speed a velocity limit allows (toppra's `JVEL_MAXSD`): where every coordinate
#: stands still, the squared speed is bounded by its square.
SPEED_CAP = 1e8
#: With torque limits the path is timed, and answered, with this many samples per step of the
#: refined path (`denser`): the torque's coefficients change faster than the path, and on the
#: crank-rocker the refined path's own samples timed the motion 1.2 % slower than a fine-grid LP.
TORQUE_GRID = 4
#: The share of each torque limit kept free at the gridpoints, for the torque between them (at
#: 10x resampling the crank-rocker's went 0.08 % past the limit without it).
TORQUE_MARGIN = 0.002


#: A limit is active at a sample where its value is at least this share of the bound.
ACTIVE_SHARE = 0.99
#: At most this many runs of active samples are reported.
MAX_ACTIVE = 50


def active_limits(values: dict[str, tuple[np.ndarray, np.ndarray]]) -> list[dict]:
    """Where each limit is active: for `values` kind -> (`(K, c)` values, `(c,)` bounds), the runs
    of consecutive samples where a column's magnitude is at least `ACTIVE_SHARE` of its (finite)
    bound, as `{"limit": kind, "column": c, "first", "last"}` in order of their first sample (at
    most `MAX_ACTIVE`)."""
    out = []
    for kind, (x, bound) in values.items():
        on = np.abs(np.nan_to_num(x)) >= ACTIVE_SHARE * np.where(np.isfinite(bound), bound, np.inf)
        for c in range(on.shape[1]):
            edges = np.diff(np.concatenate([[0], on[:, c].astype(int), [0]]))
            for first, last in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True):
                out.append({"limit": kind, "column": c, "first": int(first), "last": int(last)})
    return sorted(out, key=lambda r: (r["first"], r["limit"], r["column"]))[:MAX_ACTIVE]


def denser(lengths: np.ndarray, path: np.ndarray, parts: int = TORQUE_GRID) -> np.ndarray:
    """`path (K, n)` with `parts - 1` samples between each two, angles interpolated and projected
    onto closure: `((K - 1) parts + 1, n)`."""
    from planner import project_closure

    f = np.arange(parts) / parts
    inner = path[:-1, None, :] + f[None, :, None] * np.diff(path, axis=0)[:, None, :]
    rows = np.concatenate([inner.reshape(-1, path.shape[1]), path[-1:]])
    rows[1:-1] = project_closure(lengths, rows[1:-1])
    rows[::parts] = path  # the path's own samples exactly
    return rows


def time_optimal_seconds(samples: int, joints: int) -> float:
    """An estimate, on the safe side, of `time_optimal`'s seconds on `samples` x `joints`."""
    if kernels() is not None:
        return CORE_SECONDS_FIXED + samples * (CORE_SECONDS_PER_SAMPLE + joints * CORE_SECONDS_PER_ENTRY)
    first = 0.0 if "toppra" in sys.modules else TOPP_IMPORT_SECONDS
    return first + TOPP_SECONDS_FIXED + samples * (TOPP_SECONDS_PER_SAMPLE + joints * TOPP_SECONDS_PER_ENTRY)


def unit_duration(path: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times `(K,)` proportional to arc length over [0, 1], joint velocities and accelerations `(K, n)`."""
    t = arc_parameter(path)
    q = joint_angles(path)
    if path.shape[0] < 3:
        vel = np.repeat(((q[-1] - q[0]) / max(t[-1] - t[0], 1e-300))[None], path.shape[0], axis=0)
        return t, vel, np.zeros_like(q)
    vel = np.gradient(q, t, axis=0, edge_order=2)
    acc = np.gradient(vel, t, axis=0, edge_order=2)
    return t, vel, acc


#: A torque of `torque(q, qd, qdd)`: the actuated joints' torques `(G, a)` (NaN where singular)
#: at joint angles, rates and accelerations `(G, n)`.
TorqueOf = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


#: The torque constraint's coefficients at gridpoints: `coefficients(path, gridpoints)` gives `a`,
#: `b`, `c` `(G, a)` with the actuated joints' torques `a sdd + b sd^2 + c` (NaN rows where singular).
Coefficients = Callable[[Any, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def joint_coefficients(torque_of: TorqueOf) -> Coefficients:
    """The torque constraint's coefficients of a chain's `torque_of(q, qd, qdd)`, linear in the
    accelerations and quadratic in the rates: `c = tau(q, 0, 0)`, `a = tau(q, 0, q') - c`,
    `b = tau(q, q', q'') - c`."""

    def coefficients(path, gridpoints):
        q, qs, qss = path(gridpoints), path(gridpoints, 1), path(gridpoints, 2)
        zero = np.zeros_like(q)
        c = torque_of(q, zero, zero)
        return torque_of(q, zero, qs) - c, torque_of(q, qs, qss) - c, c

    return coefficients


def _torque_constraint(coefficients: Coefficients, limit: np.ndarray, dof: int):
    """toppra's linear second-order constraint `|tau| <= limit` from `coefficients`, vectorised over
    the gridpoints (a singular gridpoint, with no torques, is left unconstrained), discretised by
    interpolation: each interval's constant path acceleration keeps the limits at both its ends
    (by collocation the last gridpoint's torques, reached with the last interval's deceleration,
    went 3.6 % past the limit on the six-bar)."""
    from toppra.constraint import DiscretizationType, LinearConstraint
    from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

    class Torque(LinearConstraint):
        def __init__(self) -> None:
            super().__init__()
            self.dof = dof
            self.identical = True
            self.set_discretization_type(DiscretizationType.Interpolation)

        def compute_constraint_params(self, path, gridpoints):
            a, b, c = (np.array(x, dtype=float) for x in coefficients(path, gridpoints))
            bad = ~np.isfinite(a).all(axis=1) | ~np.isfinite(b).all(axis=1) | ~np.isfinite(c).all(axis=1)
            a[bad], b[bad], c[bad] = 0.0, 0.0, 0.0
            m = limit.size
            F = np.vstack([np.eye(m), -np.eye(m)])
            g = np.concatenate([limit, limit])
            return canlinear_colloc_to_interpolate(a, b, c, F, g, None, None, gridpoints, identical=True)

    return Torque()


def time_optimal(path: np.ndarray, vmax: np.ndarray, amax: np.ndarray, torque: tuple[TorqueOf, np.ndarray] | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """TOPP-RA on the joint angles of `path (K, n)`: times `(K,)`, velocities and accelerations
    `(K, n)` with `|v| <= vmax` and `|a| <= amax` at the samples (`inf`: unlimited) and, with
    `torque = (torque_of, limit (a,))`, the actuated joints' torques within `limit`, at rest at
    both ends.

    Raises RuntimeError if TOPP-RA finds no parameterisation.
    """
    q = joint_angles(path)
    s = arc_length(path)
    keep = np.concatenate([[True], np.diff(s) > 1e-12])  # the spline needs increasing s
    q, s = q[keep], s[keep]
    if s.size < 2 or s[-1] <= 0:
        return np.zeros(path.shape[0]), np.zeros_like(joint_angles(path)), np.zeros_like(joint_angles(path))
    s = s / s[-1]
    geometric = Spline(s, q)
    grid = s
    t, sd, u = parameterize(geometric, grid, vmax, amax,
                            None if torque is None else (joint_coefficients(torque[0]), torque[1]))
    dq = geometric(grid, 1)
    ddq = geometric(grid, 2)
    vel = dq * sd[:, None]
    acc = ddq * (sd * sd)[:, None] + dq * u[:, None]
    if not keep.all():  # repeated samples share the time and derivatives of their first copy
        idx = np.cumsum(keep) - 1
        t, vel, acc = t[idx], vel[idx], acc[idx]
    return t, vel, acc


def _finite_bounds(bound: np.ndarray) -> np.ndarray:
    """toppra needs finite bounds: an unlimited one (inf) gets one far above any limited one's."""
    bound = np.asarray(bound, dtype=float)
    finite = np.isfinite(bound)
    top = float(bound[finite].max()) if finite.any() else 1.0
    return np.where(finite, bound, UNLIMITED * top)


class Spline:
    """A path through samples `q` `(K, n)` at path positions `s` `(K,)`, increasing: scipy's cubic
    spline with not-a-knot ends (toppra's `SplineInterpolator`), with the interface of toppra's
    paths (`dof`, `path_interval`, `path(x, order)` `(G, n)`)."""

    def __init__(self, s: np.ndarray, q: np.ndarray) -> None:
        from scipy.interpolate import CubicSpline

        self.s, self.spline = s, CubicSpline(s, q, bc_type="not-a-knot", axis=0)

    @property
    def dof(self) -> int:
        return self.spline.c.shape[2]

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([self.s[0], self.s[-1]])

    def __call__(self, x, order: int = 0) -> np.ndarray:
        return self.spline(np.asarray(x, dtype=float), order)


#: Why the compiled TOPP-RA found no parameterisation, by its status.
_FAILURES = {1: "no speed at gridpoint {} can be brought to rest at the end",
             2: "the start at rest lies outside the speeds that can be brought to rest (gridpoint {})",
             3: "rounding left no acceleration at gridpoint {}"}


def _stage_rows(geometric, grid: np.ndarray, vmax: np.ndarray, amax: np.ndarray,
                torque: tuple[Coefficients, np.ndarray] | None):
    """The compiled TOPP-RA's constraints at gridpoints `grid` `(G,)`: the squared speed's bound
    `xmax` `(G,)` and rows `lo <= a u + b x <= hi` `(G, R)` (acceleration per coordinate, then the
    torques; a singular gridpoint's torques left unbounded)."""
    dq, ddq = np.asarray(geometric(grid, 1), dtype=float), np.asarray(geometric(grid, 2), dtype=float)
    with np.errstate(divide="ignore"):
        speed = np.min(vmax / np.abs(dq), axis=1)
    xmax = np.minimum(speed, SPEED_CAP) ** 2
    a, b = [dq], [ddq]
    lo, hi = [np.broadcast_to(-amax, dq.shape)], [np.broadcast_to(amax, dq.shape)]
    if torque is not None:
        ta, tb, tc = (np.array(x, dtype=float) for x in torque[0](geometric, grid))
        limit = (1.0 - TORQUE_MARGIN) * _finite_bounds(torque[1])
        bad = ~(np.isfinite(ta).all(axis=1) & np.isfinite(tb).all(axis=1) & np.isfinite(tc).all(axis=1))
        ta[bad], tb[bad], tc[bad] = 0.0, 0.0, 0.0
        a += [ta]
        b += [tb]
        lo += [np.where(bad[:, None], -np.inf, -limit - tc)]
        hi += [np.where(bad[:, None], np.inf, limit - tc)]
    return xmax, *(np.ascontiguousarray(np.concatenate(x, axis=1)) for x in (a, b, lo, hi))


def parameterize(geometric, grid: np.ndarray, vmax: np.ndarray, amax: np.ndarray,
                 torque: tuple[Coefficients, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """TOPP-RA along the path `geometric` (toppra's interface: `geometric(x, order)` `(G, n)`) at its
    gridpoints `grid` `(G,)`, with `|v| <= vmax` and `|a| <= amax` per coordinate (`inf`: unlimited)
    and, with `torque = (coefficients, limit (a,))`, the actuated joints' torques within `limit`, at
    rest at both ends: times `(G,)`, the path speed `sd` and the path acceleration `u` `(G,)`
    (constant from each gridpoint to the next; the last repeats). In the compiled core
    (`parameterize_reference` without it).

    Raises RuntimeError if TOPP-RA finds no parameterisation.
    """
    core = kernels()
    if core is None:
        return parameterize_reference(geometric, grid, vmax, amax, torque)
    grid = np.ascontiguousarray(grid, dtype=float)
    xmax, a, b, lo, hi = _stage_rows(geometric, grid, _finite_bounds(vmax), _finite_bounds(amax), torque)
    G = grid.size
    K, x, u = np.empty((G, 2)), np.empty(G), np.empty(G)
    status, stage = core.topp_ra(np.diff(grid), xmax, a, b, lo, hi, 0.0, 0.0, K, x, u[:-1])
    if status:
        raise RuntimeError("TOPP-RA found no feasible time parameterisation: " + _FAILURES[status].format(stage))
    u[-1] = u[-2] if G > 1 else 0.0
    return _times(grid, np.sqrt(np.maximum(x, 0.0))), np.sqrt(np.maximum(x, 0.0)), u


def _times(grid: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """Times `(G,)` at gridpoints `grid` of the path speeds `sd` `(G,)`, the path acceleration
    constant from each to the next: dt = 2 ds / (sd_i + sd_{i+1})."""
    dt = 2.0 * np.diff(grid) / np.maximum(sd[:-1] + sd[1:], 1e-300)
    return np.concatenate([[0.0], np.cumsum(dt)])


def parameterize_reference(geometric, grid: np.ndarray, vmax: np.ndarray, amax: np.ndarray,
                 torque: tuple[Coefficients, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`parameterize` by toppra (its `JointVelocityConstraint`, `JointAccelerationConstraint`, and
    the torque as a `LinearConstraint`), the compiled core's reference."""
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    vmax, amax = _finite_bounds(vmax), _finite_bounds(amax)
    constraints = [
        constraint.JointVelocityConstraint(np.stack([-vmax, vmax], axis=1)),
        constraint.JointAccelerationConstraint(np.stack([-amax, amax], axis=1)),
    ]
    if torque is not None:
        limit = _finite_bounds(torque[1])
        constraints.append(_torque_constraint(torque[0], (1.0 - TORQUE_MARGIN) * limit, vmax.size))
    instance = algo.TOPPRA(constraints, geometric, gridpoints=grid)
    sdd, sd, *_ = instance.compute_parameterization(0.0, 0.0)
    if sd is None or sdd is None or not np.all(np.isfinite(sd)):
        raise RuntimeError("TOPP-RA found no feasible time parameterisation")
    # constant path acceleration sdd[i] between gridpoints i and i+1 (toppra's ParametrizeConstAccel,
    # which exposes no times at the gridpoints)
    sd = np.maximum(sd, 0.0)
    return _times(instance.problem_data.gridpoints, sd), sd, np.concatenate([sdd, sdd[-1:]])
