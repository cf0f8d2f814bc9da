"""Trajectory files: TUM (what ``evo_ape tum gt.txt est.txt`` reads) and EuRoC ground truth.

Convention:
    TUM: one pose per line, ``timestamp tx ty tz qx qy qz qw``, seconds, metres,
    the quaternion ``W_q_B`` in scalar-*last* order (the package uses scalar
    first in memory).  EuRoC: CSV ``#timestamp [ns], p_x, p_y, p_z, q_w, q_x,
    q_y, q_z, ...`` (``state_groundtruth_estimate0/data.csv`` or
    ``mocap0/data.csv``); extra columns are ignored.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from prgflow.errors import DataError, InputError
from prgflow.io_utils import write_text_atomic


@dataclass
class Trajectory:
    t: np.ndarray  # [N] s
    pos: np.ndarray  # [N, 3] m, W
    quat: np.ndarray  # [N, 4] W_q_B (w, x, y, z)

    def __post_init__(self) -> None:
        n = len(self.t)
        if np.asarray(self.pos).shape != (n, 3) or np.asarray(self.quat).shape != (n, 4):
            raise InputError(f"trajectory needs [N] times, [N, 3] positions, [N, 4] quaternions; got "
                             f"{np.shape(self.t)}, {np.shape(self.pos)}, {np.shape(self.quat)}")


def write_tum(path: str, traj: Trajectory) -> None:
    lines = ["# timestamp tx ty tz qx qy qz qw"]
    for t, p, q in zip(traj.t, traj.pos, traj.quat):
        lines.append(f"{t:.6f} {p[0]:.6f} {p[1]:.6f} {p[2]:.6f} {q[1]:.9f} {q[2]:.9f} {q[3]:.9f} {q[0]:.9f}")
    write_text_atomic(path, "\n".join(lines) + "\n")


def _load_rows(path: str, delimiter: str | None, min_cols: int, what: str) -> np.ndarray:
    if not os.path.isfile(path):
        raise DataError(f"{what} file {path!r} does not exist")
    try:
        rows = np.loadtxt(path, comments="#", delimiter=delimiter, ndmin=2)
    except ValueError as err:
        raise DataError(f"{path!r} is not a {what} file ({err})") from None
    if rows.shape[0] == 0 or rows.shape[1] < min_cols:
        raise DataError(f"{path!r}: a {what} file needs at least {min_cols} numeric columns per line, got {rows.shape}")
    return rows


def read_tum(path: str) -> Trajectory:
    rows = _load_rows(path, None, 8, "TUM trajectory")
    return Trajectory(t=rows[:, 0], pos=rows[:, 1:4], quat=rows[:, [7, 4, 5, 6]])


def read_euroc_groundtruth(path: str) -> Trajectory:
    """Read a EuRoC ground-truth CSV (nanosecond stamps) into seconds."""
    rows = _load_rows(path, ",", 8, "EuRoC ground-truth")
    return Trajectory(t=rows[:, 0] * 1e-9, pos=rows[:, 1:4], quat=rows[:, 4:8])
