"""Serialisation of answers: fast JSON (orjson, numpy arrays natively), CSV, NumPy .npy (the
CSV's table in binary, for paths too big for text), the ROS `trajectory_msgs/JointTrajectory`
shape, and a CAD motor's `time,value` table. The tables' columns come from
`planner.mechanism.Problem.columns`."""

from __future__ import annotations

import io
import itertools
from collections.abc import Iterable

import numpy as np
import orjson

from service.endpoints import spool

JSON = "application/json"
CSV = "text/csv"
NPY = "application/x-npy"
FORMATS = ("json", "csv", "joint_trajectory", "npy", "motor_csv")
#: the formats that need times (a plan has none: 422)
TIMED = ("joint_trajectory", "motor_csv")
#: picture formats of /v1/plot -> media type
IMAGES = {"png": "image/png", "svg": "image/svg+xml"}


def _default(obj):
    if isinstance(obj, np.ndarray):  # a strided view (orjson serialises contiguous arrays only)
        return np.ascontiguousarray(obj)
    raise TypeError(f"cannot serialise {type(obj).__name__}")


def json_bytes(obj) -> bytes:
    return orjson.dumps(obj, option=orjson.OPT_SERIALIZE_NUMPY, default=_default)


#: How the CSV's numbers are written (17 significant digits: they read back exactly).
_CSV_NUMBERS = {"delimiter": ",", "fmt": "%.17g"}


def csv_bytes(names: list[str], table: np.ndarray) -> bytes:
    """Header `names`, then one row of `table (K, len(names))` per sample (17 significant digits)."""
    buf = io.StringIO()
    buf.write(",".join(names) + "\n")
    np.savetxt(buf, table, **_CSV_NUMBERS)
    return buf.getvalue().encode()


def csv_file(path: str, names: list[str], blocks: Iterable[np.ndarray]) -> int:
    """`csv_bytes` of the table whose consecutive row blocks are `blocks`, written to the file
    `path` block by block; its size in bytes."""
    with open(path, "w") as f:
        f.write(",".join(names) + "\n")
        for block in blocks:
            np.savetxt(f, block, **_CSV_NUMBERS)
        return f.tell()


def _npy_header(shape: tuple[int, int]) -> bytes:
    head = io.BytesIO()
    np.lib.format.write_array_header_1_0(head, {"descr": "<f8", "fortran_order": False, "shape": shape})
    return head.getvalue()


def npy_bytes(table: np.ndarray) -> bytes:
    """The CSV's table as a NumPy .npy file: float64 `(K, c)`, the CSV's columns in its order;
    `numpy.load` reads it (no pickle)."""
    arr = np.ascontiguousarray(table, dtype="<f8")
    return b"".join([_npy_header(arr.shape), memoryview(arr).cast("B")])  # type: ignore[arg-type]  # one copy of the table


def npy_file(path: str, shape: tuple[int, int], blocks: Iterable[np.ndarray]) -> int:
    """`npy_bytes` of the table of `shape` whose consecutive row blocks are `blocks`, written to
    the file `path` block by block (the whole table is never in memory); its size in bytes."""
    return spool.write(path, itertools.chain([_npy_header(shape)], (np.ascontiguousarray(b, dtype="<f8") for b in blocks)))


def motor_csv_bytes(times: np.ndarray, values: np.ndarray) -> bytes:
    """`time,value` lines, no header (a CAD motor's table: seconds, then the joint's angle)."""
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack([times, values]), delimiter=",", fmt="%.17g")
    return buf.getvalue().encode()


def joint_trajectory(names: list[str], times: np.ndarray, positions: np.ndarray, velocities: np.ndarray,
                     accelerations: np.ndarray, effort: np.ndarray | None = None) -> dict:
    """`{"joint_names", "points": [{"positions", "velocities", "accelerations", "effort",
    "time_from_start"}]}` (ROS trajectory_msgs/JointTrajectory) of joint angles `(K, j)` named
    `names (j,)`; `effort (K, j)` the joints' torques (empty without)."""
    sec = np.floor(times).astype(int)
    nsec = np.round((times - sec) * 1e9).astype(int)
    carry = nsec >= 1_000_000_000
    sec, nsec = sec + carry, np.where(carry, nsec - 1_000_000_000, nsec)
    points = [
        {"positions": positions[k], "velocities": velocities[k], "accelerations": accelerations[k],
         "effort": [] if effort is None else effort[k], "time_from_start": {"sec": int(sec[k]), "nanosec": int(nsec[k])}}
        for k in range(positions.shape[0])
    ]
    return {"joint_names": list(names), "points": points}
