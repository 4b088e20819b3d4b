"""Type stub of the compiled core (`planner/_core.pyx`)."""

import numpy as np

def linkage_positions(kinds: np.ndarray, ints: np.ndarray, reals: np.ndarray, U: np.ndarray, signs: np.ndarray,
                      X: np.ndarray, D: np.ndarray) -> None: ...
