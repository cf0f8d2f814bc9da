"""The one in-memory form of a flight: what the simulator writes and every log
reader returns, and what the odometry pipeline consumes.

Conventions (frames are written everywhere as ``a_T_b``: maps b-coordinates to a):
    world ``W``: z up (ENU-like, gravity = -9.81 z), x/y horizontal, metres.
    body ``B``: x forward, y left, z up (FLU).  ``gt_quat`` is ``W_q_B`` (w, x, y, z).
    camera ``C``: x right, y down, z along the optical axis (OpenCV).  The
        camera looks down: ``B_T_C`` rotates the optical axis onto body -z.
    time: seconds, float64, one clock for all sensors.
    IMU: ``gyro`` rad/s and ``accel`` m/s^2 (specific force: reads +9.81 z when
        level and still) and ``mag`` (any unit, direction matters) in body frame.
    range: distance along body -z to the ground (sonar), metres; NaN = dropout.

Damaged logs (gaps, NaN runs, cut files, bad frames) are refused or repaired
per sensor by :func:`prgflow.logpolicy.apply_policy`; what a repair dropped,
bridged or held is counted in ``FlightLog.issues``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from prgflow.errors import InputError


@dataclass
class FlightLog:
    name: str
    cam_t: np.ndarray  # [N] frame timestamps (s)
    load_frame: Callable[[int], np.ndarray]  # i -> grey uint8 [H, W] (lazy: frames can be many)
    K: np.ndarray  # [3, 3] pinhole intrinsics of the (undistorted) frames, pixels
    B_T_C: np.ndarray  # [4, 4] camera pose in the body frame
    imu_t: np.ndarray  # [M]
    gyro: np.ndarray  # [M, 3] rad/s, body
    accel: np.ndarray  # [M, 3] m/s^2 specific force, body
    mag: np.ndarray | None = None  # [M, 3] body, or None (6-DoF IMU)
    range_t: np.ndarray = field(default_factory=lambda: np.zeros(0))  # [R]
    range_m: np.ndarray = field(default_factory=lambda: np.zeros(0))  # [R], NaN = dropout
    gt_t: np.ndarray | None = None  # [G]
    gt_pos: np.ndarray | None = None  # [G, 3] W position of the body origin
    gt_quat: np.ndarray | None = None  # [G, 4] W_q_B, (w, x, y, z)
    image_size: tuple[int, int] = (640, 480)  # (width, height)
    meta: dict = field(default_factory=dict)
    # {sensor: {what: count}} of samples / frames dropped, bridged or held (prgflow.logpolicy)
    issues: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.cam_t)

    def validate(self) -> None:
        """Raise :class:`InputError` for unsorted/duplicated stamps, NaN IMU samples, bad shapes."""
        for name, t in (("cam_t", self.cam_t), ("imu_t", self.imu_t), ("range_t", self.range_t)):
            t = np.asarray(t)
            if t.size and not np.all(np.isfinite(t)):
                raise InputError(f"{self.name}: {name} has NaN/inf timestamps")
            if t.size > 1 and np.any(np.diff(t) <= 0):
                i = int(np.argmax(np.diff(t) <= 0))
                raise InputError(
                    f"{self.name}: {name} timestamps are not strictly increasing at sample {i} "
                    f"({t[i]:.6f} then {t[i + 1]:.6f}); sort the log and drop duplicates"
                )
        m = len(self.imu_t)
        for name, a in (("gyro", self.gyro), ("accel", self.accel)):
            if np.asarray(a).shape != (m, 3):
                raise InputError(f"{self.name}: {name} must be [{m}, 3], got {np.asarray(a).shape}")
            bad = ~np.isfinite(a).all(axis=1)
            if bad.any():
                raise InputError(
                    f"{self.name}: {name} has {int(bad.sum())} NaN/inf samples (first at t={self.imu_t[bad][0]:.6f} s); "
                    "drop or interpolate them before running odometry"
                )
        if len(self.cam_t) < 2:
            raise InputError(f"{self.name}: needs at least two camera frames, has {len(self.cam_t)}")
