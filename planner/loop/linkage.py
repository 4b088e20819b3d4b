"""`Linkage`: a validated planar closed chain (lengths checked once, with its topology), and the
path contract `check_path` that the planner, the refiner and the service all apply.

A `Linkage` is the small value object the rest of the code passes around (like scipy's
`Rotation`): build it once from `lengths (n,)`, then ask it for closure residuals, components,
projections onto closure, joint positions and path checks. Every method takes lists as well as
arrays.
"""

from __future__ import annotations

import numpy as np

from planner._blocks import PARALLEL_FROM
from planner.contract import ANGLE_TOL, DEFAULT_MAX_STEP, INPUT_CLOSURE_TOL, PATH_CLOSURE_TOL, STEP_RTOL
from planner.core import kernels
from planner.errors import LengthsError, PathError

from .geometry import closure_residual, largest_steps, project_closure, wrap
from .topology import Topology, classify, component_sign
from .validate import as_configuration, as_lengths, check_closes

__all__ = ["Linkage", "check_path", "component"]


class Linkage:
    """A planar single-loop linkage of revolute joints; link 0 is the fixed base.

    lengths: `(n,)` positive finite link lengths in loop order (read-only copy).
    topology: the Kapovich-Millson topology of its configuration space.

    Raises `LengthsError` (field "lengths") for lengths that are malformed; lengths that admit
    no configuration are a valid linkage whose `topology.kind` is "empty" (see `require_closable`).
    """

    __slots__ = ("lengths", "topology")

    lengths: np.ndarray
    topology: Topology

    def __init__(self, lengths: object) -> None:
        if isinstance(lengths, Linkage):
            arr, topo = lengths.lengths, lengths.topology
        else:
            arr = np.array(as_lengths(lengths), dtype=float)
            arr.setflags(write=False)
            topo = classify(arr)
        object.__setattr__(self, "lengths", arr)
        object.__setattr__(self, "topology", topo)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("a Linkage is immutable")

    def __repr__(self) -> str:
        return f"Linkage(n={self.n}, kind={self.topology.kind!r})"

    @property
    def n(self) -> int:
        """Number of links (and joints)."""
        return int(self.lengths.size)

    @property
    def total(self) -> float:
        """Sum of the lengths."""
        return float(self.lengths.sum())

    def require_closable(self) -> Linkage:
        """Return self, or raise `LengthsError` when no configuration closes (kind "empty")."""
        if self.topology.kind == "empty":
            raise LengthsError(f"`lengths` admit no configuration: {self.topology.note}")
        return self

    def residual(self, theta: object) -> np.ndarray:
        """Relative closure residual of `theta` `(n,)` or `(K, n)`: shape `()` or `(K,)`."""
        return closure_residual(self.lengths, np.asarray(theta, dtype=float))

    def configuration(self, theta: object, name: str = "theta") -> np.ndarray:
        """`theta` as a finite `(n,)` array that closes to `INPUT_CLOSURE_TOL`, or a
        `ConfigurationError` naming `name`."""
        self.require_closable()
        arr = as_configuration(theta, self.n, name, finite=False)  # check_closes names a non-finite angle
        check_closes(self.lengths, arr, name)
        return arr

    def components(self, theta: object) -> np.ndarray:
        """Component labels of `theta` `(n,)` or `(K, n)` (no checks): +1/-1 with three long
        links, 0 otherwise; an int array of shape `()` or `(K,)`."""
        th = np.asarray(theta, dtype=float)
        if not self.topology.component_links:
            return np.zeros(th.shape[:-1], dtype=int)
        return component_sign(self.topology.component_links, th)

    def component(self, theta: object, name: str = "theta") -> int:
        """Component of the closed configuration `theta (n,)` (validated): +1/-1 or 0."""
        return int(self.components(self.configuration(theta, name)))

    def project(self, theta: object) -> np.ndarray:
        """`theta` `(n,)` or `(K, n)` moved onto exact closure (base kept; for nearly closed input)."""
        return project_closure(self.lengths, np.asarray(theta, dtype=float))

    def joint_positions(self, theta: object) -> np.ndarray:
        """Joint positions `(n+1, 2)` of `theta (n,)`, or `(K, n+1, 2)` of `(K, n)`.

        Joint 0 (between link n-1 and the base) at the origin, joint i+1 at the end of link i;
        row n is the end of the last link, back at the origin when the configuration closes.
        """
        th = np.asarray(theta, dtype=float)
        joints = np.empty(th.shape[:-1] + (th.shape[-1] + 1,), dtype=complex)  # x + iy: one cumsum along the links
        joints[..., 0] = 0.0
        steps = joints[..., 1:]
        np.multiply(self.lengths, np.cos(th), out=steps.real)
        np.multiply(self.lengths, np.sin(th), out=steps.imag)
        np.cumsum(steps, axis=-1, out=steps)
        return joints.view(float).reshape(th.shape[:-1] + (th.shape[-1] + 1, 2))

    def check_path(self, path: object, max_step: float = DEFAULT_MAX_STEP, *, start: object = None,
                   goal: object = None, closure_tol: float = PATH_CLOSURE_TOL) -> np.ndarray:
        """Return `path` as a float array `(K, n)` after checking it is a valid motion.

        The contract (`planner.contract`): `K >= 2` finite samples; the ends close to
        `INPUT_CLOSURE_TOL` and every sample strictly between them to `closure_tol`; no angle
        changes by more than `max_step` (angles unwrapped); the base angle stays within
        `ANGLE_TOL`; with three long links the component never changes; when given, `path[0]`
        is `start` and `path[-1]` is `goal` modulo 2 pi (to `ANGLE_TOL`). Raises `PathError`.
        """
        n = self.n
        try:
            arr = np.asarray(path, dtype=float)
        except (TypeError, ValueError) as exc:
            raise PathError(f"`path` must be a list of configurations: {exc}") from None
        if arr.ndim != 2 or arr.shape[1] != n or arr.shape[0] < 2:
            raise PathError(f"expected `path` of shape (K, {n}) with K >= 2, got {arr.shape}")
        core = kernels()
        # every bound in one pass of the compiled core, for a path too small for the row blocks' threads (at 10,000 links
        # the threaded checks below are 1.5x faster); the checks below name a failure
        if core is not None and not self.topology.component_links and arr.size < PARALLEL_FROM:
            ends = [np.ascontiguousarray(row if end is None else end, dtype=float) for end, row in ((start, arr[0]), (goal, arr[-1]))]
            finite, inner, at_ends, step, moved, off_start, off_goal = core.path_measures(
                np.ascontiguousarray(arr), np.ascontiguousarray(self.lengths), *ends) if all(e.shape == (n,) for e in ends) else (
                False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # an end of another shape: the checks below say so
            if (finite and inner <= closure_tol and at_ends <= INPUT_CLOSURE_TOL and step <= max_step * (1 + STEP_RTOL)
                    and moved <= ANGLE_TOL and off_start <= ANGLE_TOL and off_goal <= ANGLE_TOL):
                return arr
        if not np.isfinite(arr).all():
            k, j = np.argwhere(~np.isfinite(arr))[0]
            raise PathError(f"`path[{k}][{j}]` is {arr[k, j]}: angles must be finite")
        res = self.residual(arr)
        if not (res[1:-1].max(initial=0.0) <= closure_tol and max(res[0], res[-1]) <= INPUT_CLOSURE_TOL):
            tol = np.full(arr.shape[0], float(closure_tol))
            tol[[0, -1]] = INPUT_CLOSURE_TOL
            over = np.flatnonzero(~(res <= tol))
            k = int(over[np.argmax(res[over])])
            raise PathError(f"`path[{k}]` does not close: relative closure residual {res[k]:.3e} > {tol[k]:.0e}")
        steps = largest_steps(arr)
        if not steps.max() <= max_step * (1 + STEP_RTOL):
            k = int(np.argmax(steps))
            raise PathError(
                f"`path` jumps by {steps[k]:.4g} rad between samples {k} and {k + 1}, more than "
                f"max_step = {max_step:g}: sample it more densely (angles must be unwrapped)"
            )
        base = arr[:, 0]
        moved = max(float(base.max()) - float(base[0]), float(base[0]) - float(base.min()))
        if moved > ANGLE_TOL:
            raise PathError(f"the base angle `path[:, 0]` moves by {moved:.3e} rad: link 0 is fixed")
        if self.topology.component_links:
            comp = self.components(arr)
            changed = np.flatnonzero(comp != comp[0])
            if changed.size:
                raise PathError(f"`path` changes component at sample {int(changed[0])}: it is not a motion of the mechanism")
        for name, end, row in (("start", start, arr[0]), ("goal", goal, arr[-1])):
            if end is None:
                continue
            off = float(np.abs(wrap(np.asarray(end, dtype=float) - row)).max())
            if not off <= ANGLE_TOL:
                verb = "begin" if name == "start" else "end"
                raise PathError(f"`path` does not {verb} at `{name}`: off by {off:.3e} rad")
        return arr


def check_path(lengths: object, path: object, max_step: float = DEFAULT_MAX_STEP, *, start: object = None,
               goal: object = None, closure_tol: float = PATH_CLOSURE_TOL) -> np.ndarray:
    """`Linkage(lengths).check_path(...)`: the path contract, see `Linkage.check_path`."""
    return Linkage(lengths).check_path(path, max_step, start=start, goal=goal, closure_tol=closure_tol)


def component(lengths: object, theta: object) -> int:
    """Component of the closed configuration `theta` `(n,)`: +1/-1 with three long links, else 0."""
    return Linkage(lengths).component(theta)
