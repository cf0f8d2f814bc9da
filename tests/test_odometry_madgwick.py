"""Madgwick filter against a second implementation (the ``ahrs`` package) and the truth."""

import numpy as np
import pytest

from prgflow.errors import InputError
from prgflow.odometry.madgwick import MadgwickConfig, initial_attitude, madgwick_batch
from prgflow.odometry.quaternion import quat_angle_between, quat_from_axis_angle, quat_multiply, quat_to_matrix

ahrs = pytest.importorskip("ahrs")
from ahrs.filters import Madgwick  # noqa: E402

FIELD_W = np.array([0.45, 0.0, -0.9])  # world x = magnetic north (the filter's own convention), dip down


def _simulate_imu(duration=20.0, rate=200.0, seed=0):
    """Smoothly varying body rates, jittered stamps; exact quaternion integration."""
    rng = np.random.default_rng(seed)
    n = int(duration * rate)
    t = np.cumsum(np.full(n, 1 / rate) * rng.uniform(0.8, 1.2, n))
    w_true = np.stack([0.6 * np.sin(0.7 * t), 0.5 * np.sin(0.9 * t + 1), 0.8 * np.cos(0.3 * t)], axis=1)
    q = np.empty((n, 4))
    q[0] = quat_from_axis_angle([1.0, 2.0, 0.5], 0.3)
    for i in range(1, n):
        w = 0.5 * (w_true[i - 1] + w_true[i])
        ang = np.linalg.norm(w) * (t[i] - t[i - 1])
        dq = quat_from_axis_angle(w, ang) if ang > 0 else np.array([1.0, 0, 0, 0])
        q[i] = quat_multiply(q[i - 1], dq)  # body rates act on the right of W_q_B
    R = quat_to_matrix(q)
    gyro = w_true + rng.normal(0, 0.01, (n, 3))
    accel = np.einsum("nji,j->ni", R, np.array([0, 0, 9.81])) + rng.normal(0, 0.1, (n, 3))
    mag = np.einsum("nji,j->ni", R, FIELD_W) + rng.normal(0, 0.01, (n, 3))
    return t, q, gyro, accel, mag


def _ahrs_run(t, gyro, accel, mag, q0, beta):
    f = Madgwick(gain=beta)
    out = np.empty((len(t), 4))
    out[0] = q0
    for i in range(1, len(t)):
        dt = t[i] - t[i - 1]
        if mag is None:
            out[i] = f.updateIMU(out[i - 1], gyr=gyro[i], acc=accel[i], dt=dt)
        else:
            out[i] = f.updateMARG(out[i - 1], gyr=gyro[i], acc=accel[i], mag=mag[i], dt=dt)
    return out


@pytest.mark.parametrize("use_mag", [False, True])
def test_agrees_with_ahrs_and_tracks_truth(use_mag):
    t, q_true, gyro, accel, mag = _simulate_imu(duration=10.0)
    cfg = MadgwickConfig()
    m = mag if use_mag else None
    ours = madgwick_batch(t, gyro, accel, m, cfg, q0=q_true[0])
    theirs = _ahrs_run(t, gyro, accel, m, q_true[0], cfg.beta_marg if use_mag else cfg.beta_imu)
    sign = np.sign(np.sum(ours * theirs, axis=1, keepdims=True))
    assert np.abs(ours - sign * theirs).max() < 1e-9  # same equations, same numbers
    err = np.degrees(quat_angle_between(ours, q_true))
    if use_mag:
        assert np.median(err) < 1.5 and err.max() < 4
    else:  # IMU only: tilt is observed, yaw is not; compare the tilt (body z in world)
        z_est = quat_to_matrix(ours)[:, :, 2]
        z_true = quat_to_matrix(q_true)[:, :, 2]
        tilt_err = np.degrees(np.arccos(np.clip(np.sum(z_est * z_true, axis=1), -1, 1)))
        assert np.median(tilt_err) < 1.5 and tilt_err.max() < 4


def test_converges_from_a_wrong_start():
    t, q_true, gyro, accel, mag = _simulate_imu(duration=20.0, seed=1)
    q0 = quat_multiply(q_true[0], quat_from_axis_angle([1.0, 0, 0], np.radians(30)))
    est = madgwick_batch(t, gyro, accel, mag, MadgwickConfig(beta_marg=0.2), q0=q0)
    err = np.degrees(quat_angle_between(est, q_true))
    assert err[0] > 25 and np.median(err[-400:]) < 2


def test_initial_attitude_from_still_sensor():
    q = quat_from_axis_angle([0.3, -1.0, 0.2], 0.7)
    R = quat_to_matrix(q)
    q0 = initial_attitude(R.T @ np.array([0, 0, 9.81]), R.T @ FIELD_W)
    assert np.degrees(quat_angle_between(q0, q)) < 1e-6


def test_bad_input_is_refused():
    with pytest.raises(InputError, match="strictly increasing"):
        madgwick_batch(np.array([0.0, 0.0]), np.zeros((2, 3)), np.ones((2, 3)))
    with pytest.raises(InputError, match=r"\[3, 3\]"):
        madgwick_batch(np.arange(3.0), np.zeros((3, 2)), np.ones((3, 3)))
    with pytest.raises(InputError, match="accelerometer"):
        initial_attitude(np.zeros(3))
