"""Checks every log reader runs before handing a FlightLog on: FlightLog.validate
(camera/IMU/range stamps, NaN IMU samples) plus ground truth, magnetometer and
intrinsics, each with a message that says what to fix."""

from __future__ import annotations

import numpy as np

from prgflow.errors import InputError
from prgflow.flightlog import FlightLog


def check_stamps(log_name: str, what: str, t: np.ndarray) -> None:
    """InputError unless ``t`` is finite and strictly increasing."""
    t = np.asarray(t, dtype=np.float64)
    if t.size and not np.all(np.isfinite(t)):
        raise InputError(f"{log_name}: {what} has NaN/inf timestamps")
    if t.size > 1 and np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0))
        kind = "duplicated" if t[i + 1] == t[i] else "unsorted"
        raise InputError(
            f"{log_name}: {what} timestamps are {kind} at sample {i} ({t[i]:.9f} then {t[i + 1]:.9f} s); "
            "sort the log and drop duplicates"
        )


def _check_finite(log_name: str, what: str, t: np.ndarray, values: np.ndarray) -> None:
    bad = ~np.isfinite(np.asarray(values, dtype=np.float64)).all(axis=1)
    if bad.any():
        raise InputError(
            f"{log_name}: {what} has {int(bad.sum())} NaN/inf samples (first at t={np.asarray(t)[bad][0]:.6f} s); "
            "drop or interpolate them"
        )


def validate_log(log: FlightLog) -> FlightLog:
    """Run every check; return ``log`` so readers can ``return validate_log(log)``."""
    for what, t in (("cam_t", log.cam_t), ("imu_t", log.imu_t), ("range_t", log.range_t)):
        check_stamps(log.name, what, t)
    log.validate()
    K = np.asarray(log.K, dtype=np.float64)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(f"{log.name}: camera intrinsics K must be a finite 3x3 matrix with positive focal lengths, got {K}")
    if len(log.range_m) != len(log.range_t):
        raise InputError(f"{log.name}: {len(log.range_t)} range stamps but {len(log.range_m)} range readings")
    if log.mag is not None:
        if np.asarray(log.mag).shape != (len(log.imu_t), 3):
            raise InputError(f"{log.name}: mag must be [{len(log.imu_t)}, 3] (one sample per IMU stamp), got {np.shape(log.mag)}")
        _check_finite(log.name, "mag", log.imu_t, log.mag)
    if log.gt_t is not None:
        check_stamps(log.name, "ground-truth", log.gt_t)
        n = len(log.gt_t)
        if np.shape(log.gt_pos) != (n, 3) or np.shape(log.gt_quat) != (n, 4):
            raise InputError(f"{log.name}: ground truth needs [{n}, 3] positions and [{n}, 4] quaternions")
        _check_finite(log.name, "ground truth", log.gt_t, np.hstack([log.gt_pos, log.gt_quat]))
    return log
