"""Caches bounded in bytes: least recently used entries are dropped once the entries' bytes pass
the bound, and an entry larger than the bound is computed but not kept. Thread-safe.

`bytes_lru(max_bytes)` memoises a function of hashable arguments whose result is an array or a
tuple of arrays (sized by `nbytes`); `BytesLRU` takes any value with its size given by the caller.
"""

from __future__ import annotations

import functools
from collections import OrderedDict
from collections.abc import Callable, Hashable
from threading import RLock
from typing import Any, Generic, TypeVar

import numpy as np

__all__ = ["BytesLRU", "bytes_lru", "nbytes"]

V = TypeVar("V")


def nbytes(value: object) -> int:
    """Bytes of an array, or of the arrays in a (nested) tuple or list; 64 for anything else."""
    if isinstance(value, np.ndarray):
        return int(value.nbytes)
    if isinstance(value, tuple | list):
        return sum(nbytes(v) for v in value)
    return 64


class BytesLRU(Generic[V]):
    """Values by key, least recently used dropped first while their bytes exceed `max_bytes`."""

    def __init__(self, max_bytes: int) -> None:
        self.max_bytes = int(max_bytes)
        self.items: OrderedDict[Hashable, tuple[V, int]] = OrderedDict()
        self.bytes = 0
        self.lock = RLock()

    def get(self, key: Hashable, make: Callable[[], V], size: Callable[[V], int] = nbytes) -> tuple[V, bool]:
        """The value for `key`, made by `make()` on a miss (under the lock, so made once), and
        whether it was cached."""
        with self.lock:
            if key in self.items:
                self.items.move_to_end(key)
                return self.items[key][0], True
            value = make()
            cost = int(size(value))
            if cost <= self.max_bytes:
                self.items[key] = (value, cost)
                self.bytes += cost
                self.shrink(self.max_bytes)
            return value, False

    def shrink(self, max_bytes: int) -> None:
        """Set the bound to `max_bytes` and drop entries until they fit."""
        with self.lock:
            self.max_bytes = int(max_bytes)
            while self.bytes > self.max_bytes and self.items:
                _, (_, cost) = self.items.popitem(last=False)
                self.bytes -= cost

    def keys(self) -> list[Hashable]:
        """The keys, least recently used first."""
        with self.lock:
            return list(self.items)


def bytes_lru(max_bytes: int) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Memoise a function of hashable positional arguments in a `BytesLRU` of `max_bytes`
    (its `cache` attribute)."""

    def wrap(func: Callable[..., Any]) -> Callable[..., Any]:
        cache: BytesLRU[Any] = BytesLRU(max_bytes)

        @functools.wraps(func)
        def cached(*args: Hashable) -> Any:
            return cache.get(args, lambda: func(*args))[0]

        cached.cache = cache  # type: ignore[attr-defined]
        return cached

    return wrap
