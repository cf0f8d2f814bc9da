"""Checks every log reader runs before handing a FlightLog on: the sensor policy
(:func:`prgflow.logpolicy.apply_policy`: stamps, NaN samples, IMU gaps and
coverage, refused or repaired), then FlightLog.validate, ground truth and
intrinsics, each with a message that says what to fix."""

from __future__ import annotations

import numpy as np

from prgflow.errors import InputError
from prgflow.flightlog import FlightLog
from prgflow.logpolicy import LogPolicy, apply_policy, source_of, stamp_problem


def check_stamps(log_name: str, what: str, t: np.ndarray) -> None:
    """InputError unless ``t`` is finite and strictly increasing."""
    problem = stamp_problem(t)
    if problem is not None:
        raise InputError(f"{log_name}: {what} {problem}; sort the log and drop duplicates")


def _check_finite(source: str, what: str, t: np.ndarray, values: np.ndarray) -> None:
    bad = ~np.isfinite(np.asarray(values, dtype=np.float64)).all(axis=1)
    if bad.any():
        raise InputError(
            f"{source}: {what} has {int(bad.sum())} NaN/inf samples (first at t={np.asarray(t)[bad][0]:.6f} s); "
            "drop or interpolate them"
        )


def validate_log(log: FlightLog, policy: LogPolicy = LogPolicy()) -> FlightLog:
    """Run every check; return the (possibly repaired) log, so readers can ``return validate_log(log, policy)``."""
    log = apply_policy(log, policy)
    log.validate()
    K = np.asarray(log.K, dtype=np.float64)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(f"{log.name}: camera intrinsics K must be a finite 3x3 matrix with positive focal lengths, got {K.tolist()}")
    w, h = log.image_size
    if w < 1 or h < 1:
        raise InputError(f"{source_of(log, 'cam')}: the frame size is unknown ({w}x{h} px); give the camera's resolution")
    if log.gt_t is not None:
        src = source_of(log, "gt")
        check_stamps(src, "ground-truth", log.gt_t)
        n = len(log.gt_t)
        if np.shape(log.gt_pos) != (n, 3) or np.shape(log.gt_quat) != (n, 4):
            raise InputError(f"{log.name}: ground truth needs [{n}, 3] positions and [{n}, 4] quaternions")
        _check_finite(src, "ground truth", log.gt_t, np.hstack([log.gt_pos, log.gt_quat]))
    return log
