"""Many small dense linear systems solved at once, one per sample (a linkage's Newton-Euler
equations): in the compiled core (`planner._core.solve_many`, Gaussian elimination with partial
pivoting), numpy's `linalg.solve` (LAPACK's dgesv per matrix) its reference."""

from __future__ import annotations

import numpy as np

from planner.core import kernels

__all__ = ["solve_many", "solve_many_reference"]


def _checked(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    A, b = np.asarray(A, dtype=float), np.asarray(b, dtype=float)
    if A.ndim != 3 or A.shape[1] != A.shape[2] or b.shape != A.shape[:2]:
        raise ValueError(f"A must be (K, n, n) and b (K, n), got A {A.shape} and b {b.shape}")
    return A, b


def solve_many(A: np.ndarray, b: np.ndarray, overwrite_a: bool = False) -> np.ndarray:
    """`x` `(K, n)` with `A[k] x[k] = b[k]` for `A` `(K, n, n)` and `b` `(K, n)`, NaN rows where
    `A[k]` is singular. In the compiled core (`solve_many_reference` without it), which overwrites
    `A` with its factors when `overwrite_a` (and `A` is C-ordered floats) instead of copying it."""
    A, b = _checked(A, b)
    core = kernels()
    if core is None:
        return solve_many_reference(A, b)
    x = np.array(b, dtype=float, order="C")
    core.solve_many(np.ascontiguousarray(A) if overwrite_a else np.array(A, dtype=float, order="C"), x)
    return x


def solve_many_reference(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`solve_many` by numpy's `linalg.solve`: all at once, or one by one when one is singular."""
    A, b = _checked(A, b)
    try:
        return np.linalg.solve(A, b[..., None])[..., 0]
    except np.linalg.LinAlgError:  # a singular matrix among them: one by one
        x = np.full(b.shape, np.nan)
        for k in range(A.shape[0]):
            try:
                x[k] = np.linalg.solve(A[k], b[k])
            except np.linalg.LinAlgError:
                continue
        return x
