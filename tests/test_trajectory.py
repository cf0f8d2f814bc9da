"""Trajectory alignment and errors: recover known transforms, exact error values, TUM round trip."""

import numpy as np
import pytest

from prgflow.errors import DataError, InputError, RegistryError
from prgflow.odometry.quaternion import quat_from_axis_angle, quat_to_matrix, rot_z
from prgflow.trajectory import (
    Trajectory,
    align,
    ground_truth_at,
    read_euroc_groundtruth,
    read_tum,
    relative_drift,
    trajectory_errors,
    trajectory_length,
    write_tum,
)


def _curve(n=200, seed=0):
    rng = np.random.default_rng(seed)
    s = np.linspace(0, 2 * np.pi, n)
    return np.stack([np.cos(s) * 2, np.sin(2 * s), 0.3 * np.sin(3 * s) + 1], axis=1) + 0.01 * rng.normal(size=(n, 3))


def _random_rotation(seed):
    rng = np.random.default_rng(seed)
    return quat_to_matrix(quat_from_axis_angle(rng.normal(size=3), rng.uniform(0.3, 3.0)))


@pytest.mark.parametrize("method,scale,full_rotation", [("se3", 1.0, True), ("sim3", 1.7, True), ("posyaw", 1.0, False)])
def test_alignment_recovers_a_known_transform(method, scale, full_rotation):
    gt = _curve()
    R = _random_rotation(3) if full_rotation else rot_z(1.1)
    t = np.array([0.5, -2.0, 0.7])
    # est = inverse transform of gt, so that align(est, gt) must give back (scale, R, t)
    est = ((gt - t) @ R) / scale
    al = align(est, gt, method)
    assert al.scale == pytest.approx(scale, rel=1e-9)
    np.testing.assert_allclose(al.R, R, atol=1e-9)
    np.testing.assert_allclose(al.t, t, atol=1e-9)
    np.testing.assert_allclose(al.apply(est), gt, atol=1e-9)


def test_posyaw_does_not_hide_tilt_and_sim3_hides_scale():
    gt = _curve()
    tilted = gt @ quat_to_matrix(quat_from_axis_angle([1.0, 0, 0], 0.2)).T
    assert trajectory_errors(tilted, gt, "posyaw")[0].rmse_m > 0.05
    assert trajectory_errors(tilted, gt, "se3")[0].rmse_m < 1e-9
    scaled = 0.8 * gt
    assert trajectory_errors(scaled, gt, "sim3")[0].rmse_m < 1e-9
    assert trajectory_errors(scaled, gt, "posyaw")[0].rmse_m > 0.05


def test_errors_of_a_known_offset_without_alignment():
    gt = np.stack([np.linspace(0, 3, 31), np.zeros(31), np.ones(31)], axis=1)
    est = gt + np.array([0.03, -0.04, 0.0])
    err, _ = trajectory_errors(est, gt, "none")
    assert err.length_m == pytest.approx(3.0)
    assert err.rmse_m == pytest.approx(0.05)
    assert (err.err_x_m, err.err_y_m, err.err_z_m) == pytest.approx((0.03, 0.04, 0.0))
    assert err.rmse_pct_of_length == pytest.approx(100 * 0.05 / 3)
    assert err.drift_pct == pytest.approx(0.0, abs=1e-9)  # a constant offset does not drift


def test_relative_drift_of_a_scale_error_is_the_scale_error():
    gt = np.stack([np.linspace(0, 10, 101), np.zeros(101), np.zeros(101)], axis=1)
    assert relative_drift(1.02 * gt, gt) == pytest.approx(2.0, rel=1e-6)


def test_length_and_interpolation():
    assert trajectory_length(np.array([[0, 0, 0], [3, 4, 0], [3, 4, 1.0]])) == pytest.approx(6.0)
    t = np.array([0.0, 1.0, 2.0])
    p = np.array([[0, 0, 0], [1, 2, 3], [2, 4, 6.0]])
    q = ground_truth_at(np.array([0.5, 1.5, 3.0]), t, p, max_gap_s=2)
    np.testing.assert_allclose(q[:2], [[0.5, 1, 1.5], [1.5, 3, 4.5]])
    assert np.isnan(q[2]).all()


def test_bad_input_is_refused():
    with pytest.raises(InputError, match=r"\[N, 3\]"):
        align(np.zeros((5, 2)), np.zeros((5, 2)))
    with pytest.raises(InputError, match="NaN"):
        align(np.full((5, 3), np.nan), np.zeros((5, 3)))
    with pytest.raises(RegistryError, match="posyaw"):
        align(np.zeros((5, 3)), np.zeros((5, 3)), "sim4")


def test_tum_round_trip_and_euroc(tmp_path):
    t = np.array([0.0, 0.5, 1.0])
    pos = np.arange(9.0).reshape(3, 3)
    quat = np.array([[1.0, 0, 0, 0], [0.5, 0.5, 0.5, 0.5], [0, 1.0, 0, 0]])
    write_tum(str(tmp_path / "est.txt"), Trajectory(t, pos, quat))
    first = (tmp_path / "est.txt").read_text().splitlines()[1].split()
    assert first[-1] == "1.000000000"  # scalar last on disk
    back = read_tum(str(tmp_path / "est.txt"))
    np.testing.assert_allclose(back.pos, pos)
    np.testing.assert_allclose(back.quat, quat)
    (tmp_path / "gt.csv").write_text("#timestamp,x,y,z,qw,qx,qy,qz\n1000000000,1,2,3,1,0,0,0,9,9\n")
    gt = read_euroc_groundtruth(str(tmp_path / "gt.csv"))
    assert gt.t[0] == pytest.approx(1.0) and gt.pos[0].tolist() == [1, 2, 3]
    with pytest.raises(DataError, match="does not exist"):
        read_tum(str(tmp_path / "missing.txt"))


def test_the_share_of_a_hover_s_path_is_nan_not_a_huge_percentage():
    from prgflow.trajectory.errors import trajectory_errors

    gt = np.zeros((50, 3)) + np.linspace(0, 1e-15, 50)[:, None]  # a hover: rounding-level motion
    est = gt + np.array([0.01, 0.0, 0.0])
    e, _ = trajectory_errors(est, gt, "none")
    assert np.isnan(e.rmse_pct_of_length) and e.rmse_m == pytest.approx(0.01, abs=1e-9)
    moving = np.stack([np.linspace(0, 2, 50), np.zeros(50), np.zeros(50)], axis=1)  # 2 m
    e, _ = trajectory_errors(moving + [0.01, 0, 0], moving, "none")
    assert e.rmse_pct_of_length == pytest.approx(0.5)
