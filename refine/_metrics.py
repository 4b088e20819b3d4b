"""Path quality measures, computed on the same arc-length resampling for before and after."""

from __future__ import annotations

import numpy as np

import planner

from ._paths import resample

RESAMPLE = 200


def smoothness(path: np.ndarray, count: int = RESAMPLE) -> float:
    """Squared second differences of the arc-length resampling, scaled like the integral of
    |theta''|^2 over a unit parameter: lower is smoother."""
    x = resample(path, count)
    d2 = x[2:] - 2 * x[1:-1] + x[:-2]
    return float((count - 1) ** 3 * np.sum(d2 * d2))


def max_kink(path: np.ndarray, count: int = RESAMPLE) -> float:
    """Largest angle (radians) between consecutive tangents of the arc-length resampling."""
    x = resample(path, count)
    t = np.diff(x, axis=0)
    norm = np.linalg.norm(t, axis=1)
    ok = (norm[:-1] > 0) & (norm[1:] > 0)
    if not ok.any():
        return 0.0
    cos = np.sum(t[:-1] * t[1:], axis=1)[ok] / (norm[:-1] * norm[1:])[ok]
    return float(np.arccos(np.clip(cos, -1.0, 1.0)).max())


def closure_max(lengths: np.ndarray, path: np.ndarray) -> float:
    """Largest relative closure residual over the samples strictly between the ends (0 without
    any: the ends are the input's, held to the input tolerance)."""
    if path.shape[0] <= 2:
        return 0.0
    return float(planner.closure_residual(lengths, path[1:-1]).max())
