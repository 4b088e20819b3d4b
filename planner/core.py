"""Which core runs the hot loops: the compiled one (`planner._core`, built from
`planner/_core.pyx` by Cython when the package is installed), or, where it is missing, the numpy
references it is the twin of. Nothing falls back silently: `nbar` says at start which core runs,
`/healthz` reports it, and CI and the installed-wheel test require the compiled one.
"""

from __future__ import annotations

from types import ModuleType

__all__ = ["CORE", "MISSING", "compiled"]

compiled: ModuleType | None
try:
    from planner import _core as compiled
except ImportError as exc:  # a source tree that was not built, or a build without a compiler
    compiled = None
    MISSING = f"the compiled core (planner._core) is missing ({exc}): the numpy references run, slower"
else:
    MISSING = ""

#: "compiled" or "numpy".
CORE = "compiled" if compiled is not None else "numpy"
