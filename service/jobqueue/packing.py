"""Stored answers, compact: a chunk's answers (a batch's lines, or a single job's answer) kept as
their float arrays in binary and the rest as compressed JSON, and rebuilt when fetched into the
very bytes `service.endpoints.export.json_bytes` writes.

A path's angles are most of an answer, and as JSON text each float64 takes about 19 bytes. The
answers are packed straight from the dicts the endpoints build, in one `orjson.dumps` each:

- every float64 array (a path `(K, n)`, velocities, times `(K,)`, pivots `(K, n, 2)`) is taken
  out where orjson meets it (its `default` hook) and a token written in its place, unique to the
  packer (a random nonce: no string of an answer can be it); its rows are XORed with the row
  before (the first kept), which zeroes the bits that neighbouring samples share, and all
  arrays' bytes are split into the eight byte planes of their float64s and compressed with
  Zstandard (level 1); any other array is written as `json_bytes` writes it;
- what is left (the lines' JSON with the tokens) is compressed too, after a header with the
  nonce and each array's shape, in order.

A six-bar plan batch packs to about 0.2x its ndjson bytes (`python -m bench.jobs`). Rebuilding
undoes the XOR exactly (bits, not arithmetic) and writes each array's JSON where its token was:
the same bytes, since orjson writes compact JSON (a value's text is the same wherever it stands)
and a float64 the same shortest way each time.

Layout: `MAGIC`, the sizes of the two parts (little-endian u32), the text (zstd of the JSON
header `[lines, nonce, [shape, ...]]`, a newline, then the JSON with tokens) and the arrays'
planes (zstd).
"""

from __future__ import annotations

import math
import secrets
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

MAGIC = b"NBP3"
#: Zstandard levels of the text and of the arrays (1: about 300 MB/s on the planes).
TEXT_LEVEL, ARRAY_LEVEL = 3, 1
_SIZES = struct.Struct("<II")


def _xor_rows(arr: np.ndarray) -> np.ndarray:
    """`arr`'s float64 bits as `(rows, -1)` uint64, each row XORed with the row before."""
    bits = np.ascontiguousarray(arr).view(np.uint64).reshape(arr.shape[0], -1)
    out = bits.copy()
    out[1:] ^= bits[:-1]
    return out.ravel()


class Packer:
    """Answers added one by one (`add`), then packed (`pack`)."""

    def __init__(self) -> None:
        self.nonce = secrets.token_hex(8)
        self.token = "\x00" + self.nonce  # written by orjson as `"\u0000<nonce>"`
        self.texts: list[bytes] = []
        self.shapes: list[list[int]] = []
        self.bits: list[np.ndarray] = []

    def _hook(self, node: Any) -> Any:
        """orjson's `default`: a float64 array taken out (its token in its place), anything else
        as `json_bytes` writes it."""
        if type(node) is np.ndarray and node.dtype == np.float64 and node.ndim and node.size:
            self.shapes.append(list(node.shape))
            self.bits.append(_xor_rows(node))
            return self.token
        return orjson.Fragment(json_bytes(node))

    def add(self, answer: dict) -> None:
        """One answer (a dict of JSON values and numpy arrays, as `json_bytes` takes)."""
        self.texts.append(orjson.dumps(answer, default=self._hook))

    def pack(self, lines: bool) -> bytes:
        """The answers packed: as JSON lines (each ending in a newline) when `lines`, else the
        one answer as a JSON document."""
        header = orjson.dumps([lines, self.nonce, self.shapes])
        text = zstd.compress(b"\n".join([header, *self.texts]), level=TEXT_LEVEL)
        bits = np.concatenate(self.bits) if self.bits else np.empty(0, np.uint64)
        planes = zstd.compress(np.ascontiguousarray(bits.view(np.uint8).reshape(-1, 8).T).tobytes(), level=ARRAY_LEVEL)
        return MAGIC + _SIZES.pack(len(text), len(planes)) + text + planes


def unpack(packed: bytes) -> bytes:
    """The JSON (lines, or one document) of what was packed, as `json_bytes` writes it."""
    if not packed.startswith(MAGIC):
        raise ValueError(f"not a packed answer (no {MAGIC!r} header)")
    n_text, n_planes = _SIZES.unpack_from(packed, len(MAGIC))
    at = len(MAGIC) + _SIZES.size
    header, _, text = zstd.decompress(packed[at:at + n_text]).partition(b"\n")
    lines, nonce, shapes = orjson.loads(header)
    planes = np.frombuffer(zstd.decompress(packed[at + n_text:at + n_text + n_planes]), dtype=np.uint8)
    bits = np.ascontiguousarray(planes.reshape(8, -1).T).view(np.uint64).ravel()
    pieces = text.split(orjson.dumps("\x00" + nonce))
    if len(pieces) != len(shapes) + 1:
        raise ValueError(f"a packed answer with {len(pieces) - 1} array tokens for {len(shapes)} arrays")
    out, used = [pieces[0]], 0
    for shape, after in zip(shapes, pieces[1:], strict=True):
        size = math.prod(shape)
        rows = np.bitwise_xor.accumulate(bits[used:used + size].reshape(shape[0], -1), axis=0)
        out += [orjson.dumps(rows.view(np.float64).reshape(shape), option=orjson.OPT_SERIALIZE_NUMPY), after]
        used += size
    body = b"".join(out)
    return body + b"\n" if lines and body else body


__all__ = ["MAGIC", "Packer", "unpack"]
