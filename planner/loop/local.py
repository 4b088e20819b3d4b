"""The paper's local method (section 4, equation 3): the baseline a user would try first.

Break the loop at the base's left end (joint 0): links 1..n-1 form an open chain rooted at the
base's right end, its free end should sit on joint 0. Each step solves, in the least-squares
sense, `[J; alpha I] dtheta = [x_desired - x_current; gain * (theta_goal - theta)]` with `J`
the 2 x (n-1) Jacobian of the free end; the step is capped so no angle moves more than
`max_step`. It succeeds when every angle is within `goal_tol` of the goal while the closure
residual stayed within `closure_tol` throughout; it fails when it stalls or runs out of steps.
Purely local: it cannot know whether a path exists, and it gets stuck where closure and
attraction balance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import closure_residual, wrap
from .validate import as_configuration, as_lengths, check_closes, check_same_base


@dataclass(frozen=True)
class LocalOptions:
    """alpha: weight of the attraction rows against closure; gain: fraction of the goal error
    asked for per step; max_step: largest angle change per step (rad); goal_tol (rad) and
    closure_tol (relative residual) define success; max_iter and stall_iter bound the work.

    Lengths are normalised to sum 1, so alpha does not depend on scale. The closure error of
    this controller settles near alpha^2 times the remaining goal distance (measured: about
    1e-2 relative at alpha = 0.1, whatever max_step), hence alpha = 0.02 with closure_tol =
    1e-3 (0.1 % of the total length). The paper states neither."""

    alpha: float = 0.02
    gain: float = 0.2
    max_step: float = 0.05
    goal_tol: float = 1e-3
    closure_tol: float = 1e-3
    max_iter: int = 3000
    stall_iter: int = 100


@dataclass(frozen=True)
class LocalResult:
    """success; path `(K, n)` of the configurations visited; iterations; the final goal error
    (largest angle difference, rad) and the largest closure residual along the path."""

    success: bool
    path: np.ndarray
    iterations: int
    goal_error: float
    closure_max: float


def local_plan(lengths, start, goal, options: LocalOptions | None = None) -> LocalResult:
    """Run the local method from `start` toward `goal` (both `(n,)`, closed, same base angle)."""
    opts = options or LocalOptions()
    L = as_lengths(lengths)
    n = L.size
    unit = L / L.sum()
    S = as_configuration(start, n, "start")
    G = as_configuration(goal, n, "goal")
    check_closes(L, S, "start")
    check_closes(L, G, "goal")
    check_same_base(S, G)
    target = S + wrap(G - S)  # the goal on the branch nearest the start
    theta = S.copy()
    rows = [theta.copy()]
    eye = opts.alpha * np.eye(n - 1)
    best, since_best, worst_closure = np.inf, 0, 0.0
    success = False
    it = 0
    for it in range(1, opts.max_iter + 1):
        c, s = np.cos(theta), np.sin(theta)
        end = np.array([unit @ c, unit @ s])  # free end minus joint 0, per unit of total length
        jac = np.vstack([-unit[1:] * s[1:], unit[1:] * c[1:]])
        rhs = np.concatenate([-end, opts.alpha * opts.gain * (target[1:] - theta[1:])])
        step, *_ = np.linalg.lstsq(np.vstack([jac, eye]), rhs, rcond=None)
        biggest = np.abs(step).max()
        if biggest > opts.max_step:
            step *= opts.max_step / biggest
        theta = theta.copy()
        theta[1:] += step
        rows.append(theta)
        worst_closure = max(worst_closure, float(closure_residual(L, theta)))
        error = float(np.abs(target - theta).max())
        if error <= opts.goal_tol and worst_closure <= opts.closure_tol:
            success = True
            break
        if error < best - 1e-9:
            best, since_best = error, 0
        else:
            since_best += 1
            if since_best >= opts.stall_iter:
                break
    path = np.array(rows)
    return LocalResult(success, path, it, float(np.abs(target - path[-1]).max()), worst_closure)
