"""Stored answers, compact: a chunk's answers (a batch's lines, or a single job's answer) kept as
their float arrays in binary and the rest as compressed JSON, and rebuilt when fetched into the
very bytes `service.endpoints.export.json_bytes` writes.

A path's angles are most of an answer, and as JSON text each float64 takes about 19 bytes. The
answers are packed straight from the dicts the endpoints build, before any JSON is written:

- every float64 array (a path `(K, n)`, velocities, times `(K,)`, pivots `(K, n, 2)`) is taken
  out; its rows are XORed with the row before (the first kept), which zeroes the bits that
  neighbouring samples share, and all arrays' bytes are split into the eight byte planes of
  their float64s and compressed with Zstandard (level 1);
- what is left (the JSON skeleton, with `null` where an array was, and each array's key path
  and shape) is written once with `json_bytes` and compressed too.

A six-bar plan batch packs to about 0.19x its ndjson bytes, at about 0.1 ms an item
(`python -m bench.jobs`). Rebuilding
undoes the XOR exactly (bits, not arithmetic), puts each array back and writes the line again:
the same bytes, since orjson writes a float64 the same shortest way each time.

Layout: `MAGIC`, the sizes of the two parts (little-endian u32), the skeleton (zstd of the JSON
`[newline, [[entry, [[key path, shape], ...]], ...]]`) and the arrays' planes (zstd).
"""

from __future__ import annotations

import struct
import sys
from typing import Any

import numpy as np
import orjson

from service.endpoints.export import json_bytes

if sys.version_info >= (3, 14):
    from compression import zstd
else:  # the same module, backported (backports.zstd)
    from backports import zstd

MAGIC = b"NBP2"
#: Zstandard levels of the skeleton and of the arrays (1: about 300 MB/s on the planes).
SKELETON_LEVEL, ARRAY_LEVEL = 3, 1
_SIZES = struct.Struct("<II")
#: What may hold an array (everything else is a JSON scalar, kept as it is).
_CONTAINERS = (dict, list, tuple, np.ndarray)


def _xor_rows(arr: np.ndarray) -> np.ndarray:
    """`arr`'s float64 bits as `(rows, -1)` uint64, each row XORed with the row before."""
    bits = np.ascontiguousarray(arr).view(np.uint64).reshape(arr.shape[0], -1)
    out = bits.copy()
    out[1:] ^= bits[:-1]
    return out.ravel()


class Packer:
    """Answers added one by one (`add`), then packed (`pack`)."""

    def __init__(self) -> None:
        self.entries: list = []
        self.bits: list[np.ndarray] = []

    def _extract(self, node: Any, path: list, places: list) -> Any:
        kind = type(node)
        if kind is dict:
            return {k: self._extract(v, [*path, k], places) if type(v) in _CONTAINERS else v for k, v in node.items()}
        if kind is np.ndarray:
            if node.dtype != np.float64 or node.ndim == 0 or not node.size:
                return node
            places.append([path, list(node.shape)])
            self.bits.append(_xor_rows(node))
            return None
        if kind in (list, tuple) and node and type(node[0]) in _CONTAINERS:  # of dicts, arrays or lists
            return [self._extract(v, [*path, i], places) if type(v) in _CONTAINERS else v for i, v in enumerate(node)]
        return node

    def add(self, answer: dict) -> None:
        """One answer (a dict of JSON values and numpy arrays, as `json_bytes` takes)."""
        places: list = []
        self.entries.append([self._extract(answer, [], places), places])

    def pack(self, lines: bool) -> bytes:
        """The answers packed: as JSON lines (each ending in a newline) when `lines`, else the
        one answer as a JSON document."""
        head = zstd.compress(json_bytes([lines, self.entries]), level=SKELETON_LEVEL)
        bits = np.concatenate(self.bits) if self.bits else np.empty(0, np.uint64)
        planes = zstd.compress(np.ascontiguousarray(bits.view(np.uint8).reshape(-1, 8).T).tobytes(), level=ARRAY_LEVEL)
        return MAGIC + _SIZES.pack(len(head), len(planes)) + head + planes


def _put(node: Any, path: list, value: np.ndarray) -> Any:
    if not path:
        return value
    node[path[0]] = _put(node[path[0]], path[1:], value)
    return node


def unpack(packed: bytes) -> bytes:
    """The JSON (lines, or one document) of what was packed, as `json_bytes` writes it."""
    if not packed.startswith(MAGIC):
        raise ValueError(f"not a packed answer (no {MAGIC!r} header)")
    n_head, n_planes = _SIZES.unpack_from(packed, len(MAGIC))
    at = len(MAGIC) + _SIZES.size
    lines, entries = orjson.loads(zstd.decompress(packed[at:at + n_head]))
    planes = np.frombuffer(zstd.decompress(packed[at + n_head:at + n_head + n_planes]), dtype=np.uint8)
    bits = np.ascontiguousarray(planes.reshape(8, -1).T).view(np.uint64).ravel()
    out, used = [], 0
    for obj, places in entries:
        for path, shape in places:
            size = int(np.prod(shape))
            rows = np.bitwise_xor.accumulate(bits[used:used + size].reshape(shape[0], -1), axis=0)
            obj = _put(obj, path, rows.view(np.float64).reshape(shape))
            used += size
        out.append(orjson.dumps(obj, option=orjson.OPT_SERIALIZE_NUMPY))
    if not lines:
        return out[0] if out else b""
    return b"".join(line + b"\n" for line in out)


__all__ = ["MAGIC", "Packer", "unpack"]
