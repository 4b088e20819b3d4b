"""Which core runs the hot loops: the compiled one (`planner._core`, built from
`planner/_core.pyx` by Cython when the package is installed), or the numpy references it is the
twin of, where it is missing or `NBAR_CORE=numpy` asks for them. Nothing falls back silently:
`nbar` says at start which core runs, `/healthz` reports it, and CI and the installed-wheel test
require the compiled one.

Every dispatcher asks `kernels()` at each call, so `reference()` runs a block of code on the
numpy references (the benchmarks' same-run baseline; not for concurrent callers, as it switches
the whole process).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from types import ModuleType

__all__ = ["CORE", "MISSING", "compiled", "kernels", "reference"]

compiled: ModuleType | None
try:
    from planner import _core as compiled
except ImportError as exc:  # a source tree that was not built, or a build without a compiler
    compiled = None
    MISSING = f"the compiled core (planner._core) is missing ({exc}): the numpy references run, slower"
else:
    MISSING = ""
if compiled is not None and os.environ.get("NBAR_CORE", "").strip().lower() == "numpy":
    compiled = None
    MISSING = "NBAR_CORE=numpy: the numpy references run, not the compiled core (planner._core)"

_active: list[ModuleType | None] = [compiled]

#: "compiled" or "numpy".
CORE = "compiled" if compiled is not None else "numpy"


def kernels() -> ModuleType | None:
    """The compiled core's module, or None where the numpy references run."""
    return _active[0]


@contextmanager
def reference() -> Iterator[None]:
    """Run the enclosed code on the numpy references (the whole process, for a benchmark's baseline)."""
    before = _active[0]
    _active[0] = None
    try:
        yield
    finally:
        _active[0] = before
