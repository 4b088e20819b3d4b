"""Type stub of the compiled core (`planner/_core.pyx`)."""

import numpy as np

def linkage_positions(kinds: np.ndarray, ints: np.ndarray, reals: np.ndarray, U: np.ndarray, signs: np.ndarray,
                      X: np.ndarray, D: np.ndarray) -> None: ...
def topp_ra(delta: np.ndarray, xmax: np.ndarray, a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray,
            x_start: float, x_end: float, K: np.ndarray, x: np.ndarray, u: np.ndarray) -> tuple[int, int]: ...
