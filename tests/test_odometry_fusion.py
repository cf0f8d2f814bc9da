"""The ESKF of prgflow.odometry.fusion against known truth.

The synthetic flight is analytic: position, acceleration and attitude are closed
forms, so the exact specific force ``f_B = W_R_B^T (a_W - g)`` and the exact pair
displacements are known (world z up, g = -9.81 e_z, body FLU, as in
prgflow.flightlog).  No rendering, except the one end-to-end CLI test.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from prgflow.errors import ConfigError, InputError
from prgflow.odometry.deadreckon import hold_failures
from prgflow.odometry.fusion import GRAVITY_W, FusionConfig, eskf_fuse
from prgflow.odometry.pipeline import PipelineConfig

IMU_HZ, FRAME_DT = 200.0, 4 / 90.0  # the simulator's IMU rate; every 4th frame of a 90 Hz camera
W = 2 * np.pi / 12.0  # rad/s


def _truth(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position [n, 3], acceleration [n, 3] (world) and W_R_B [n, 3, 3] of a smooth loop with tilt and yaw."""
    p = np.stack([1.5 * np.sin(W * t), 1.0 * (1 - np.cos(2 * W * t)), 1.5 + 0.2 * np.sin(W * t)], axis=1)
    a = np.stack([-1.5 * W**2 * np.sin(W * t), 4.0 * W**2 * np.cos(2 * W * t), -0.2 * W**2 * np.sin(W * t)], axis=1)
    euler = np.stack([0.08 * np.sin(1.3 * t), 0.06 * np.cos(0.9 * t), 0.4 + 0.3 * np.sin(0.2 * t)], axis=1)  # roll, pitch, yaw
    R = Rotation.from_euler("xyz", euler).as_matrix()
    return p, a, R


def _flight(seconds: float = 20.0):
    imu_t = np.arange(0.0, seconds + 1e-9, 1 / IMU_HZ)
    t = np.arange(0.0, seconds - 0.1, FRAME_DT)
    _, a, R_imu = _truth(imu_t)
    f_B = np.einsum("mji,mj->mi", R_imu, a - GRAVITY_W)  # R^T (a - g)
    p, _, _ = _truth(t)
    return t, p, imu_t, f_B, R_imu


def _fuse(t, d, imu_t, f_B, R_imu, p_true, conf=None, heights=None, config=FusionConfig()):
    conf = np.ones(len(t) - 1) if conf is None else conf
    heights = p_true[:, 2] if heights is None else heights
    return eskf_fuse(t, d, conf, heights, imu_t, f_B, R_imu, p_true[0], config)


def _rmse_xy(est: np.ndarray, truth: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((est[:, :2] - truth[:, :2]) ** 2, axis=1))))


def _rmse(est: np.ndarray, truth: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((est - truth) ** 2, axis=1))))


def test_perfect_measurements_reproduce_the_truth():
    t, p, imu_t, f_B, R_imu = _flight()
    res = _fuse(t, np.diff(p, axis=0), imu_t, f_B, R_imu, p)
    assert res.pos.shape == p.shape and res.pos_cov.shape == (len(t), 3, 3)
    assert np.abs(res.pos - p).max() < 1e-3
    assert res.vis_used.all() and not res.vis_rejected.any() and res.alt_used.all()
    # horizontal position is unobservable (its sigma grows, at most as dead-reckoning's random walk
    # of sigma_d per pair); the altimeter keeps the height's sigma at the sonar's
    sig_d = FusionConfig().vis_vel_sigma[0] * FRAME_DT
    sig_xy = np.sqrt(res.pos_cov[:, 0, 0])
    assert np.all(np.diff(sig_xy) >= -1e-12) and sig_xy[-1] <= sig_d * np.sqrt(len(t) - 1)
    assert np.sqrt(res.pos_cov[:, 2, 2]).max() <= FusionConfig().altimeter_sigma + 1e-9


def test_constant_accelerometer_bias_is_estimated():
    t, p, imu_t, f_B, R_imu = _flight(30.0)
    bias = np.array([0.12, -0.08, 0.06])  # m/s^2, body
    # the attitude is exact here, so no attitude leakage is modelled
    cfg = FusionConfig(attitude_sigma_rad=0.0, accel_bias_sigma0=0.2)
    res = _fuse(t, np.diff(p, axis=0), imu_t, f_B + bias, R_imu, p, config=cfg)
    assert np.abs(res.accel_bias[-1] - bias).max() < 0.01
    assert np.abs(res.pos - p).max() < 0.01


def test_outlier_is_gated_and_zero_confidence_is_skipped():
    t, p, imu_t, f_B, R_imu = _flight(10.0)
    d = np.diff(p, axis=0)
    bad, skipped = 100, 150
    d[bad] += np.array([0.3, -0.2, 0.1])  # 8 m/s of spurious velocity for one pair
    d[skipped] = np.array([5.0, 5.0, 5.0])
    conf = np.ones(len(d))
    conf[skipped] = 0.0
    res = _fuse(t, d, imu_t, f_B, R_imu, p, conf=conf)
    assert res.vis_rejected[bad] and not res.vis_used[bad]
    assert res.vis_skipped[skipped] and not res.vis_used[skipped]
    assert res.vis_rejected.sum() == 1 and res.vis_skipped.sum() == 1
    assert np.abs(res.pos - p).max() < 0.01
    # dead-reckoning the same displacements keeps both errors for ever
    dr = np.concatenate([p[:1], p[0] + np.cumsum(d, axis=0)])
    assert np.abs(dr[-1] - p[-1]).max() > 0.3


def _noisy(seed: int = 7):
    """The synthetic flight as a flow estimator and sensors would see it (seeded):
    an accelerometer with bias and white noise; per pair 5 cm/s white visual noise,
    5 % bad frames (0.5 m/s, confidence 0.1), 5 gross outliers (3 m/s per axis,
    full confidence) and 3 % failed pairs (NaN); a 2 cm altimeter."""
    t, p, imu_t, f_B, R_imu = _flight(20.0)
    rng = np.random.default_rng(seed)
    n = len(t) - 1
    f_noisy = f_B + np.array([0.04, -0.03, 0.05]) + rng.normal(0, FusionConfig().accel_noise_density * np.sqrt(IMU_HZ), f_B.shape)
    white = rng.normal(0, 0.05 * FRAME_DT, (n, 3))
    d = np.diff(p, axis=0) + white
    bad = rng.random(n) < 0.05
    d[bad] += rng.normal(0, 0.5 * FRAME_DT, (int(bad.sum()), 3))
    gross = rng.choice(np.nonzero(~bad)[0], 5, replace=False)
    d[gross] += 3.0 * FRAME_DT * rng.choice([-1.0, 1.0], (5, 3))
    failed = rng.random(n) < 0.03
    d[failed] = np.nan
    conf = np.where(bad, 0.1, 1.0)
    h = p[:, 2] + rng.normal(0, 0.02, len(t))
    return t, p, imu_t, f_noisy, R_imu, d, conf, h, np.diff(p, axis=0) + white


def _dead_reckon(t: np.ndarray, d: np.ndarray, h: np.ndarray, p0: np.ndarray) -> np.ndarray:
    """What the pipeline does without fusion: hold the last velocity over failures, z from the altimeter."""
    d_held, _ = hold_failures(d, np.diff(t))
    pos = np.concatenate([p0[None], p0 + np.cumsum(d_held, axis=0)])
    pos[:, 2] = h
    return pos


def test_noisy_measurements_fuse_better_than_dead_reckoning():
    t, p, imu_t, f_B, R_imu, d, conf, h, _ = _noisy()
    res = _fuse(t, d, imu_t, f_B, R_imu, p, conf=conf, heights=h)
    dr = _dead_reckon(t, d, h, p[0])
    rmse_fused, rmse_dr = _rmse(res.pos, p), _rmse(dr, p)
    assert rmse_fused < 0.3 * rmse_dr, (rmse_fused, rmse_dr)
    assert res.vis_rejected.sum() >= 3  # most gross outliers gated
    assert np.sqrt(np.mean((res.pos[:, 2] - p[:, 2]) ** 2)) < 0.02  # the altimeter bounds z, smoothed
    # the covariance is honest: the error is within 3 sigma almost everywhere
    sig = np.sqrt(np.einsum("nii->ni", res.pos_cov))
    assert np.mean(np.all(np.abs(res.pos - p) < 3 * sig + 1e-9, axis=1)) > 0.9


def test_white_visual_noise_alone_is_not_made_worse():
    # With white errors only, a causal filter cannot beat dead-reckoning horizontally: the IMU has no
    # absolute velocity, so the position at t_k rests on the sum of the displacements up to t_k either
    # way.  It must not be worse, and its height (altimeter fused with the IMU) is better.
    t, p, imu_t, f_B, R_imu, _, _, h, d_white = _noisy()
    res = _fuse(t, d_white, imu_t, f_B, R_imu, p, heights=h)
    dr = _dead_reckon(t, d_white, h, p[0])
    assert _rmse_xy(res.pos, p) < 1.1 * _rmse_xy(dr, p)
    assert np.sqrt(np.mean((res.pos[:, 2] - p[:, 2]) ** 2)) < 0.6 * np.sqrt(np.mean((h - p[:, 2]) ** 2))


def test_bad_inputs_and_config_are_clear_errors():
    t, p, imu_t, f_B, R_imu = _flight(2.0)
    with pytest.raises(InputError, match="displacements"):
        _fuse(t, np.zeros((3, 3)), imu_t, f_B, R_imu, p)
    with pytest.raises(InputError, match="heights"):
        _fuse(t, np.diff(p, axis=0), imu_t, f_B, R_imu, p, heights=np.zeros(3))
    with pytest.raises(ConfigError, match="gate_prob"):
        FusionConfig(gate_prob=0.0)
    with pytest.raises(ConfigError, match="vis_vel_sigma"):
        FusionConfig(vis_vel_sigma=(0.05, 0.0, 0.1))
    with pytest.raises(ConfigError, match="fusion must be one of"):
        PipelineConfig(fusion="ekf")
    with pytest.raises(ConfigError, match="bad value"):
        FusionConfig.from_dict({"max_rejects": "five"})
    assert FusionConfig.from_dict({"vis_vel_sigma": [0.1, 0.1, 0.2]}).vis_vel_sigma == (0.1, 0.1, 0.2)


def test_fly_with_eskf_end_to_end(tmp_path, capsys):
    from prgflow.cli.main import main

    out, js, cfg = tmp_path / "fly", tmp_path / "rows.json", tmp_path / "sensors.json"
    cfg.write_text(json.dumps({"altimeter_sigma": 0.03, "vis_vel_sigma": [0.05, 0.05, 0.1]}))
    rc = main(["fly", "--trajectory", "line", "--duration", "4", "--estimator", "oracle", "--fusion", "none", "eskf",
               "--fusion-config", str(cfg), "--no-plot", "--out", str(out), "--json", str(js)])
    assert rc == 0
    data = json.loads(js.read_text())
    assert data["config"]["fusion"] == ["none", "eskf"] and data["config"]["fusion_config"]["altimeter_sigma"] == 0.03
    rows = {r["estimator"]: r for r in data["rows"]}
    assert set(rows) == {"oracle", "oracle+eskf"} and rows["oracle+eskf"]["fusion"] == "eskf"
    assert rows["oracle+eskf"]["rmse_m"] < 0.03
    assert (out / "line-oracle+eskf-est.txt").exists() and (out / "line-oracle-est.txt").exists()
    assert "oracle+eskf" in capsys.readouterr().out
    cfg.write_text(json.dumps({"altimeter_noise": 0.03}))  # a misspelt field: one clear line, before any flight
    assert main(["fly", "--fusion", "eskf", "--fusion-config", str(cfg)]) == 2
    assert "unknown fusion config field" in capsys.readouterr().err


def test_odometry_command_with_eskf_on_a_written_log(tmp_path):
    import prgflow.simulation as sim
    from prgflow.cli.main import main

    sim.write_euroc(sim.simulate_flight("line", seed=0, duration=2.0), str(tmp_path / "log"))
    js = tmp_path / "summary.json"
    assert main(["odometry", str(tmp_path / "log"), "--estimator", "fft", "--fusion", "eskf", "--json", str(js)]) == 0
    summary = json.loads(js.read_text())
    assert summary["fusion"] == "eskf" and summary["fusion_pairs"]["used"] > 0.8 * (summary["poses"] - 1)
    assert summary["errors_posyaw"]["rmse_m"] < 0.05
