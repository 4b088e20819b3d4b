"""Serialisation of answers: fast JSON (orjson, numpy arrays natively), CSV, NumPy .npy (the
CSV's table in binary, for paths too big for text), and the ROS `trajectory_msgs/JointTrajectory`
shape."""

from __future__ import annotations

import io

import numpy as np
import orjson

from planner import joint_angles

JSON = "application/json"
CSV = "text/csv"
NPY = "application/x-npy"
FORMATS = ("json", "csv", "joint_trajectory", "npy")
#: picture formats of /v1/plot -> media type
IMAGES = {"png": "image/png", "svg": "image/svg+xml"}


def json_bytes(obj) -> bytes:
    return orjson.dumps(obj, option=orjson.OPT_SERIALIZE_NUMPY)


def csv_bytes(first: str, param: np.ndarray, path: np.ndarray) -> bytes:
    """Header `first,theta_0,...,theta_{n-1}`, then one row per sample (17 significant digits)."""
    n = path.shape[1]
    buf = io.StringIO()
    buf.write(",".join([first] + [f"theta_{i}" for i in range(n)]) + "\n")
    np.savetxt(buf, np.column_stack([param, path]), delimiter=",", fmt="%.17g")
    return buf.getvalue().encode()


def npy_bytes(param: np.ndarray, path: np.ndarray) -> bytes:
    """The CSV's table as a NumPy .npy file: float64 `(K, n+1)`, column 0 the parameter (`s` or
    `t`), then `theta_0 .. theta_{n-1}`; `numpy.load` reads it (no pickle)."""
    buf = io.BytesIO()
    np.save(buf, np.column_stack([param, path]), allow_pickle=False)
    return buf.getvalue()


def joint_trajectory(times: np.ndarray, path: np.ndarray, velocities: np.ndarray, accelerations: np.ndarray) -> dict:
    """`{"joint_names", "points": [{"positions", "velocities", "accelerations", "time_from_start"}]}`
    with joint angles as positions (joint i between links i-1 and i)."""
    q = joint_angles(path)
    sec = np.floor(times).astype(int)
    nsec = np.round((times - sec) * 1e9).astype(int)
    carry = nsec >= 1_000_000_000
    sec, nsec = sec + carry, np.where(carry, nsec - 1_000_000_000, nsec)
    points = [
        {"positions": q[k], "velocities": velocities[k], "accelerations": accelerations[k],
         "time_from_start": {"sec": int(sec[k]), "nanosec": int(nsec[k])}}
        for k in range(q.shape[0])
    ]
    return {"joint_names": [f"joint_{i}" for i in range(q.shape[1])], "points": points}
