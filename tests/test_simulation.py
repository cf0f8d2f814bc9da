"""The simulator against known truth: integrated IMU, projected poses, the paper's lengths and limits."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from prgflow.errors import InputError, RegistryError
from prgflow.simulation import TRAJECTORIES, FlightConfig, make_trajectory, simulate_flight
from prgflow.simulation.camera import DOWNWARD_B_T_C, CameraModel, ground_footprint, intrinsics_from_fov
from prgflow.simulation.flight import body_poses
from prgflow.simulation.imu import ImuConfig, simulate_imu
from prgflow.simulation.sonar import SonarConfig, simulate_sonar, true_range
from prgflow.simulation.texture import TextureConfig
from prgflow.simulation.trajectories import GRAVITY, VOLUME_M

# a small, quick texture for the rendering tests (the default one takes seconds to build)
FAST_TEXTURE = TextureConfig(metres_per_pixel=0.003, photos="procedural:4", n_procedural=3)
FAST = FlightConfig(texture=FAST_TEXTURE)


@pytest.fixture(scope="module")
def trajectories():
    return {name: make_trajectory(name, seed=1) for name in TRAJECTORIES}


@pytest.mark.parametrize("name", TRAJECTORIES.names())
def test_lengths_speeds_and_volume_match_the_paper(trajectories, name):
    traj = trajectories[name]
    t = np.linspace(0, traj.duration, 40001)
    p = traj.position(t)
    length = np.linalg.norm(np.diff(p, axis=0), axis=1).sum()
    assert length == pytest.approx(TRAJECTORIES.get(name).paper_length_m, rel=0.01)
    speed = np.linalg.norm(traj.velocity(t), axis=1)
    assert speed.max() <= 1.5  # paper: top speed 1.5 m/s
    moving = (t > traj.hover_s) & (t < traj.duration - traj.hover_s)
    assert length / (t[moving][-1] - t[moving][0]) == pytest.approx(0.5, abs=0.02)  # paper: mean about 0.5 m/s
    for k, (lo, hi) in enumerate(VOLUME_M):
        assert lo <= p[:, k].min() and p[:, k].max() <= hi
    assert 1.0 <= p[:, 2].min() and p[:, 2].max() <= 2.5
    assert p[:, 2].max() - p[:, 2].min() >= 0.3  # altitude changes
    tilt = np.degrees(np.arccos(np.clip(traj.rotation(t[::40]).as_matrix()[:, 2, 2], -1, 1)))
    assert 1.0 < tilt.max() < 20.0  # attitude changes, as a quadrotor tilts to accelerate


def test_attitude_tilts_towards_the_acceleration(trajectories):
    # differential flatness: body z is parallel to a + g e_z (up to the small excitation)
    traj = trajectories["square"]
    t = np.linspace(traj.hover_s, traj.duration - traj.hover_s, 500)
    z_b = traj.rotation(t).as_matrix()[:, :, 2]
    thrust = traj.acceleration(t) + [0, 0, GRAVITY]
    angle = np.degrees(np.arccos(np.sum(z_b * thrust, axis=1) / np.linalg.norm(thrust, axis=1)))
    assert angle.max() < 2 * 1.5 * np.sqrt(2) + 0.1  # two sinusoids of <= 1.5 deg per axis


def test_accelerometer_reads_plus_g_and_gyro_zero_when_hovering(trajectories):
    traj = trajectories["circle"]
    t = np.linspace(0, traj.hover_s * 0.95, 50)
    ideal = simulate_imu(traj, t, ImuConfig(noise=False), np.random.default_rng(0))
    np.testing.assert_allclose(ideal.accel, np.tile([0, 0, GRAVITY], (50, 1)), atol=1e-6)
    np.testing.assert_allclose(ideal.gyro, 0, atol=1e-6)


@pytest.mark.parametrize("name", ["figure8", "moon"])
def test_ideal_imu_integrates_back_to_the_trajectory(trajectories, name):
    traj = trajectories[name]
    rate = 1000.0
    t = np.arange(traj.hover_s, traj.hover_s + 6.0, 1 / rate)
    imu = simulate_imu(traj, t, ImuConfig(rate_hz=rate, noise=False), np.random.default_rng(0))
    R = traj.rotation(t[:1])
    v, p = traj.velocity(t[:1])[0], traj.position(t[:1])[0]
    g = np.array([0, 0, -GRAVITY])
    dt = 1 / rate
    for k in range(len(t) - 1):
        a0 = R.apply(imu.accel[k])[0] + g
        R = R * Rotation.from_rotvec(0.5 * (imu.gyro[k] + imu.gyro[k + 1]) * dt)  # midpoint rate
        a1 = R.apply(imu.accel[k + 1])[0] + g
        p = p + v * dt + (2 * a0 + a1) / 6 * dt**2
        v = v + 0.5 * (a0 + a1) * dt
    assert np.linalg.norm(p - traj.position(t[-1:])[0]) < 0.01  # 1 cm after 6 s of pure dead-reckoning
    assert np.degrees((R.inv() * traj.rotation(t[-1:])).magnitude()[0]) < 0.05


def test_imu_white_noise_matches_the_stated_density(trajectories):
    cfg = ImuConfig(rate_hz=200, gyro_bias_walk=0, accel_bias_walk=0)
    t = np.arange(0, 0.9, 1 / 200)  # hover: the truth is constant
    imu = simulate_imu(trajectories["line"], np.tile(t, 20), cfg, np.random.default_rng(3))
    assert np.std(imu.gyro, axis=0).mean() == pytest.approx(cfg.gyro_noise_density * np.sqrt(200), rel=0.1)
    assert np.std(imu.accel, axis=0).mean() == pytest.approx(cfg.accel_noise_density * np.sqrt(200), rel=0.1)


def test_sonar_slant_range_noise_and_dropouts(trajectories):
    traj = trajectories["moon"]
    t = np.linspace(0, traj.duration, 4000)
    ideal = simulate_sonar(traj, t, SonarConfig(noise=False), np.random.default_rng(0))
    R = traj.rotation(t).as_matrix()
    np.testing.assert_allclose(ideal, traj.position(t)[:, 2] / R[:, 2, 2], rtol=1e-12)
    noisy = simulate_sonar(traj, t, SonarConfig(), np.random.default_rng(1))
    assert np.isnan(noisy).mean() == pytest.approx(0.03, abs=0.012)
    good = ~np.isnan(noisy)
    inlier = np.abs(noisy - ideal) < 0.1
    assert (good & ~inlier).sum() / good.sum() == pytest.approx(0.02, abs=0.012)  # outliers
    assert np.std((noisy - ideal)[good & inlier]) == pytest.approx(0.01 + 0.005 * 1.6, rel=0.25)
    capped = simulate_sonar(traj, t, SonarConfig(noise=False, max_range_m=1.5), np.random.default_rng(0))
    assert np.all(np.isnan(capped) == (true_range(traj, t) > 1.5))


def test_intrinsics_give_the_paper_field_of_view():
    K = CameraModel().K
    diag = np.hypot(640, 480) / 2
    assert np.degrees(2 * np.arctan(diag / K[0, 0])) == pytest.approx(22.0)
    assert intrinsics_from_fov(640, 480, 22.0)[0, 2] == pytest.approx(319.5)
    with pytest.raises(InputError, match="field of view"):
        intrinsics_from_fov(640, 480, 190)


@pytest.mark.parametrize("name", TRAJECTORIES.names())
def test_camera_never_sees_the_texture_edge(trajectories, name):
    traj = trajectories[name]
    t = np.arange(0, traj.duration, 1 / 30)
    cfg = TextureConfig()  # the default texture's extent (building it is not needed)
    x0, x1, y0, y1 = cfg.extent_m
    K = CameraModel().K
    for W_T_B in body_poses(traj, t):
        corners = ground_footprint(K, W_T_B @ DOWNWARD_B_T_C, 640, 480)
        assert corners[:, 0].min() > x0 + 0.5 and corners[:, 0].max() < x1 - 0.5
        assert corners[:, 1].min() > y0 + 0.5 and corners[:, 1].max() < y1 - 0.5


@pytest.fixture(scope="module")
def flight():
    return simulate_flight("figure8", seed=2, config=FAST)


def test_rendered_pixels_are_the_texture_seen_through_the_true_pose(flight):
    # a second implementation: cast each pixel's ray to Z = 0 and sample the texture there
    renderer = flight.meta["renderer"]
    tex = renderer.texture
    i = 700
    frame = flight.load_frame(i).astype(np.float64)
    W_T_C = renderer.camera_pose(flight.cam_t[i])
    rng = np.random.default_rng(0)
    uv = np.stack([rng.uniform(5, 634, 300), rng.uniform(5, 474, 300)], axis=1)
    rays = (W_T_C[:3, :3] @ np.linalg.solve(flight.K, np.c_[uv, np.ones(300)].T)).T
    ground = W_T_C[:3, 3] + (-W_T_C[2, 3] / rays[:, 2])[:, None] * rays
    x0, _x1, _y0, y1 = FAST_TEXTURE.extent_m
    tu = (ground[:, 0] - x0) / FAST_TEXTURE.metres_per_pixel
    tv = (y1 - ground[:, 1]) / FAST_TEXTURE.metres_per_pixel
    level0 = tex.levels[0].astype(np.float32)
    expected = cv2.remap(level0, tu.astype(np.float32)[None], tv.astype(np.float32)[None], cv2.INTER_LINEAR)[0]
    observed = cv2.remap(frame.astype(np.float32), uv[:, 0].astype(np.float32)[None], uv[:, 1].astype(np.float32)[None],
                         cv2.INTER_NEAREST)[0]
    # nearest-pixel readout vs. exact sampling: agree to the texture's local variation
    assert np.median(np.abs(observed - expected)) < 3.0
    assert np.corrcoef(observed, expected)[0, 1] > 0.97


def test_a_tracked_texture_feature_moves_as_the_true_poses_project_it(flight):
    renderer = flight.meta["renderer"]
    i, j = 400, 404  # four frames apart, as the odometry uses them
    f_i, f_j = flight.load_frame(i), flight.load_frame(j)
    T_i, T_j = renderer.camera_pose(flight.cam_t[i]), renderer.camera_pose(flight.cam_t[j])
    errors = []
    for u, v in [(200, 160), (420, 300), (320, 240), (150, 350)]:
        # ground point under pixel (u, v) of frame i, projected into frame j
        ray = T_i[:3, :3] @ np.linalg.solve(flight.K, [u, v, 1.0])
        X = T_i[:3, 3] - T_i[2, 3] / ray[2] * ray
        x_j = flight.K @ (np.linalg.inv(T_j) @ np.r_[X, 1])[:3]
        expected = x_j[:2] / x_j[2]
        tmpl = f_i[v - 15 : v + 16, u - 15 : u + 16]
        score = cv2.matchTemplate(f_j, tmpl, cv2.TM_CCOEFF_NORMED)
        _min, best, _minloc, loc = cv2.minMaxLoc(score)
        # parabolic sub-pixel refinement of the correlation peak
        x, y = loc
        dx = 0.5 * (score[y, x - 1] - score[y, x + 1]) / (score[y, x - 1] - 2 * score[y, x] + score[y, x + 1])
        dy = 0.5 * (score[y - 1, x] - score[y + 1, x]) / (score[y - 1, x] - 2 * score[y, x] + score[y + 1, x])
        found = np.array([x + 15 + dx, y + 15 + dy])
        assert best > 0.9
        errors.append(np.linalg.norm(found - expected))
    assert np.linalg.norm(expected - [150, 350]) > 5  # the feature really moved
    assert max(errors) < 0.5


def test_same_seed_same_flight_and_noise_changes_frames():
    a = simulate_flight("line", seed=4, duration=1.0, config=FAST)
    b = simulate_flight("line", seed=4, duration=1.0, config=FAST)
    c = simulate_flight("line", seed=4, duration=1.0, camera_noise=True, config=FAST)
    np.testing.assert_array_equal(a.load_frame(50), b.load_frame(50))
    np.testing.assert_array_equal(a.gyro, b.gyro)
    assert len(a) == 91 and a.cam_t[1] == pytest.approx(1 / 90)
    diff = c.load_frame(50).astype(float) - a.load_frame(50)
    assert 2.0 < np.std(diff) < 40.0
    np.testing.assert_array_equal(c.load_frame(50), c.load_frame(50))  # noise is seeded per frame


def test_bad_requests_get_clear_errors():
    with pytest.raises(RegistryError, match="circle"):
        simulate_flight("spiral")
    with pytest.raises(InputError, match="duration"):
        simulate_flight("line", duration=100.0, config=FAST)
    log = simulate_flight("line", duration=0.2, config=FAST)
    with pytest.raises(InputError, match="out of range"):
        log.load_frame(len(log))
