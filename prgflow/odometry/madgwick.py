"""Madgwick's gradient-descent attitude filter (IMU and MARG), pure NumPy.

Reference: S. O. H. Madgwick, "An efficient orientation filter for inertial and
inertial/magnetic sensor arrays", internal report, University of Bristol, 2010.
Equation numbers below are that report's.

Convention:
    The state is ``W_q_B`` (w, x, y, z), body-to-world, as in
    :mod:`prgflow.flightlog`: world z up, so a still, level accelerometer reads
    ``+g z`` (specific force) and the filter's gravity reference is ``e_z``.
    With a magnetometer the world x axis is the horizontal component of the
    magnetic field (the report's ``b = [b_x, 0, b_z]``), so the estimated yaw
    differs from a log's world frame by a constant; trajectory alignment with
    position + yaw removes it.  Gyro in rad/s, time in seconds, one ``dt`` per
    sample (no fixed rate is assumed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from prgflow.errors import InputError


@dataclass(frozen=True)
class MadgwickConfig:
    """``beta``: gain of the gradient step, ``sqrt(3/4) * gyro error`` (eq. 50);
    0.033 (IMU) / 0.041 (MARG) are the usual defaults.  ``use_mag`` picks MARG
    when a magnetometer is there."""

    beta_imu: float = 0.033
    beta_marg: float = 0.041
    use_mag: bool = True


def _gyro_rate(q: tuple[float, ...], g: np.ndarray) -> list[float]:
    # (eq. 12)  q_dot_omega = 1/2 q (x) [0, omega]
    w, x, y, z = q
    gx, gy, gz = float(g[0]), float(g[1]), float(g[2])
    return [
        0.5 * (-x * gx - y * gy - z * gz),
        0.5 * (w * gx + y * gz - z * gy),
        0.5 * (w * gy - x * gz + z * gx),
        0.5 * (w * gz + x * gy - y * gx),
    ]


def _gravity_residual(q: tuple[float, ...], a: np.ndarray) -> tuple[list[float], list[list[float]]]:
    # (eq. 25) f_g = q* (x) [0,0,0,1] (x) q - a  (= R^T e_z - a) and its Jacobian (eq. 26)
    w, x, y, z = q
    f = [2 * (x * z - w * y) - a[0], 2 * (w * x + y * z) - a[1], 2 * (0.5 - x * x - y * y) - a[2]]
    J = [[-2 * y, 2 * z, -2 * w, 2 * x], [2 * x, 2 * w, 2 * z, 2 * y], [0.0, -4 * x, -4 * y, 0.0]]
    return f, J


def _field_residual(q: tuple[float, ...], m: np.ndarray) -> tuple[list[float], list[list[float]]]:
    w, x, y, z = q
    # (eq. 45) h = q (x) m (x) q*: the measured field in the world frame;
    # (eq. 46) b = [sqrt(h_x^2 + h_y^2), 0, h_z]: its reference, heading removed
    R0 = (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y))
    R1 = (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x))
    R2 = (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y))
    hx = R0[0] * m[0] + R0[1] * m[1] + R0[2] * m[2]
    hy = R1[0] * m[0] + R1[1] * m[1] + R1[2] * m[2]
    bz = R2[0] * m[0] + R2[1] * m[1] + R2[2] * m[2]
    bx = math.hypot(hx, hy)
    # (eq. 29) f_b = q* (x) b (x) q - m  (= R^T b - m) and its Jacobian (eq. 30)
    f = [
        2 * bx * (0.5 - y * y - z * z) + 2 * bz * (x * z - w * y) - m[0],
        2 * bx * (x * y - w * z) + 2 * bz * (w * x + y * z) - m[1],
        2 * bx * (w * y + x * z) + 2 * bz * (0.5 - x * x - y * y) - m[2],
    ]
    J = [
        [-2 * bz * y, 2 * bz * z, -4 * bx * y - 2 * bz * w, -4 * bx * z + 2 * bz * x],
        [-2 * bx * z + 2 * bz * x, 2 * bx * y + 2 * bz * w, 2 * bx * x + 2 * bz * z, -2 * bx * w + 2 * bz * y],
        [2 * bx * y, 2 * bx * z - 4 * bz * x, 2 * bx * w - 4 * bz * y, 2 * bx * x],
    ]
    return f, J


def _step(q: np.ndarray, gyro: np.ndarray, accel: np.ndarray, mag: np.ndarray | None, dt: float, beta: float) -> np.ndarray:
    qn = q / math.sqrt(float(q @ q))
    qt = (float(qn[0]), float(qn[1]), float(qn[2]), float(qn[3]))
    q_dot = _gyro_rate(qt, gyro)
    a_norm = math.sqrt(float(accel @ accel))
    if a_norm > 0:
        f, J = _gravity_residual(qt, accel / a_norm)
        if mag is not None:
            m_norm = math.sqrt(float(mag @ mag))
            if m_norm > 0:
                # (eq. 31, 32) stack the gravity and field residuals
                fb, Jb = _field_residual(qt, mag / m_norm)
                f, J = f + fb, J + Jb
        # (eq. 34) gradient = J^T f
        grad = [sum(J[r][c] * f[r] for r in range(len(f))) for c in range(4)]
        g_norm = math.sqrt(sum(v * v for v in grad))
        if g_norm > 0:
            # (eq. 33) q_dot = q_dot_omega - beta * grad / |grad|
            q_dot = [q_dot[i] - beta * grad[i] / g_norm for i in range(4)]
    # (eq. 13) integrate over this sample's dt, then renormalise
    out = np.array([qt[i] + q_dot[i] * dt for i in range(4)])
    return out / np.linalg.norm(out)


def madgwick_imu_step(q: np.ndarray, gyro: np.ndarray, accel: np.ndarray, dt: float, beta: float = 0.033) -> np.ndarray:
    """One IMU update: a-priori ``W_q_B`` -> a-posteriori, gyro rad/s, accel any unit."""
    return _step(np.asarray(q, float), np.asarray(gyro, float), np.asarray(accel, float), None, float(dt), beta)


def madgwick_marg_step(
    q: np.ndarray, gyro: np.ndarray, accel: np.ndarray, mag: np.ndarray, dt: float, beta: float = 0.041
) -> np.ndarray:
    """One MARG update (gyro + accel + magnetometer)."""
    m = np.asarray(mag, float)
    return _step(np.asarray(q, float), np.asarray(gyro, float), np.asarray(accel, float), m, float(dt), beta)


def initial_attitude(accel: np.ndarray, mag: np.ndarray | None = None) -> np.ndarray:
    """``W_q_B`` of a still sensor from gravity (and the field's heading).

    World z is the measured specific force; world x is the field's horizontal
    part, or (no magnetometer) the body x axis projected on the horizontal.
    """
    from prgflow.odometry.quaternion import matrix_to_quat

    a = np.asarray(accel, float)
    if not np.isfinite(a).all() or np.linalg.norm(a) == 0:
        raise InputError(f"cannot initialise attitude from accelerometer sample {a}; need a finite non-zero reading")
    z_b = a / np.linalg.norm(a)  # world z in body coordinates
    ref = np.asarray(mag, float) if mag is not None and np.linalg.norm(mag) > 0 else np.array([1.0, 0.0, 0.0])
    x_b = ref - (ref @ z_b) * z_b
    if np.linalg.norm(x_b) < 1e-9:  # field (or body x) parallel to gravity: any heading
        x_b = np.array([0.0, 1.0, 0.0]) - z_b[1] * z_b
    x_b /= np.linalg.norm(x_b)
    y_b = np.cross(z_b, x_b)
    # the rows of W_R_B are the world axes written in body coordinates
    return matrix_to_quat(np.stack([x_b, y_b, z_b]))


def madgwick_batch(
    t: np.ndarray,
    gyro: np.ndarray,
    accel: np.ndarray,
    mag: np.ndarray | None = None,
    config: MadgwickConfig = MadgwickConfig(),
    q0: np.ndarray | None = None,
) -> np.ndarray:
    """Run the filter over a whole IMU log: ``[M]`` times -> ``[M, 4]`` ``W_q_B``.

    Sample 0 is ``q0`` (default: :func:`initial_attitude` of sample 0); sample
    ``i`` updates sample ``i - 1`` with ``dt = t[i] - t[i-1]``.
    """
    t = np.asarray(t, float)
    gyro = np.asarray(gyro, float)
    accel = np.asarray(accel, float)
    n = len(t)
    if gyro.shape != (n, 3) or accel.shape != (n, 3):
        raise InputError(f"gyro {gyro.shape} and accel {accel.shape} must both be [{n}, 3] like the {n} timestamps")
    if n and (np.any(np.diff(t) <= 0) or not np.isfinite(t).all()):
        raise InputError("IMU timestamps must be finite and strictly increasing; sort the log and drop duplicates")
    use_mag = config.use_mag and mag is not None
    if use_mag:
        mag = np.asarray(mag, float)
        if mag.shape != (n, 3):
            raise InputError(f"mag must be [{n}, 3], got {mag.shape}")
    out = np.empty((n, 4))
    if n == 0:
        return out
    q = initial_attitude(accel[0], mag[0] if use_mag else None) if q0 is None else np.asarray(q0, float)
    out[0] = q / np.linalg.norm(q)
    beta = config.beta_marg if use_mag else config.beta_imu
    dts = np.diff(t)
    for i in range(1, n):
        out[i] = _step(out[i - 1], gyro[i], accel[i], mag[i] if use_mag else None, float(dts[i - 1]), beta)
    return out
