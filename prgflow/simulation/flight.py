"""``simulate_flight``: one seeded simulated flight as a :class:`~prgflow.flightlog.FlightLog`.

Sensors and rates (defaults; see ``docs/simulation.md``): camera 640 x 480 at
90 Hz (frames rendered lazily on ``load_frame(i)``, LRU-cached), IMU at 200 Hz,
sonar at 20 Hz, motion-capture ground truth at 100 Hz, all on one clock that
starts at 0 s.  The same ``seed`` gives the same flight, frame for frame.

Convention:
    those of :mod:`prgflow.flightlog` (world z up, body FLU, camera OpenCV,
    ``gt_quat = W_q_B`` as (w, x, y, z)); ``W_T_C = W_T_B @ B_T_C``.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
from dataclasses import dataclass, field

import numpy as np

from prgflow.errors import InputError
from prgflow.flightlog import FlightLog
from prgflow.simulation.camera import DOWNWARD_B_T_C, CameraModel, CameraNoise, degrade, render_view
from prgflow.simulation.imu import ImuConfig, simulate_imu
from prgflow.simulation.sonar import SonarConfig, simulate_sonar
from prgflow.simulation.texture import GroundTexture, TextureConfig, build_texture
from prgflow.simulation.trajectories import TRAJECTORIES, Trajectory, TrajectoryConfig, make_trajectory

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FlightConfig:
    camera: CameraModel = field(default_factory=CameraModel)
    camera_noise: CameraNoise = field(default_factory=CameraNoise)
    imu: ImuConfig = field(default_factory=ImuConfig)
    sonar: SonarConfig = field(default_factory=SonarConfig)
    texture: TextureConfig = field(default_factory=TextureConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    gt_rate_hz: float = 100.0  # Vicon, as in the paper
    frame_cache: int = 32  # frames kept by the LRU cache of load_frame


def body_poses(traj: Trajectory, t: np.ndarray) -> np.ndarray:
    """``W_T_B`` at times ``t`` as ``[n, 4, 4]``."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    T = np.tile(np.eye(4), (len(t), 1, 1))
    T[:, :3, :3] = traj.rotation(t).as_matrix()
    T[:, :3, 3] = traj.position(t)
    return T


class FrameRenderer:
    """``i -> grey uint8 frame``: renders frame ``i`` at ``cam_t[i]`` (deterministic per ``(seed, i)``)."""

    def __init__(
        self,
        traj: Trajectory,
        texture: GroundTexture,
        camera: CameraModel,
        B_T_C: np.ndarray,
        cam_t: np.ndarray,
        noise: CameraNoise | None,
        seed: int,
        cache: int = 32,
    ) -> None:
        self.traj, self.texture, self.camera, self.B_T_C = traj, texture, camera, B_T_C
        self.cam_t, self.noise, self.seed = cam_t, noise, seed
        self.K = camera.K
        self._cached = functools.lru_cache(maxsize=cache)(self._render)

    def camera_pose(self, t: float) -> np.ndarray:
        """``W_T_C`` at time ``t``."""
        return body_poses(self.traj, np.array([t]))[0] @ self.B_T_C

    def _view(self, t: float) -> np.ndarray:
        return render_view(self.texture, self.K, self.camera_pose(t), self.camera.width, self.camera.height)

    def _render(self, i: int) -> np.ndarray:
        t = float(self.cam_t[i])
        if self.noise is None:
            return np.clip(self._view(t) + 0.5, 0, 255).astype(np.uint8)
        n = self.noise
        rng = np.random.default_rng([self.seed, 31, i])
        # motion blur: average the views over the exposure, centred on the frame time
        offsets = np.linspace(-n.exposure_s / 2, n.exposure_s / 2, max(n.motion_blur_samples, 1))
        img = np.mean([self._view(t + dt) for dt in offsets], axis=0)
        phase = np.random.default_rng([self.seed, 37]).uniform(0, 2 * np.pi)
        gain = 1.0 + n.exposure_swing * (np.sin(2 * np.pi * 0.15 * t + phase) + rng.normal(0.0, 1.0 / 3))
        return degrade(img, n, gain, rng)

    def __call__(self, i: int) -> np.ndarray:
        if not 0 <= int(i) < len(self.cam_t):
            raise InputError(f"frame index {i} out of range: the flight has {len(self.cam_t)} frames")
        return self._cached(int(i))


def flown_length(traj: Trajectory, duration: float, rate_hz: float = 1000.0) -> float:
    """Length (m) of the path flown in the first ``duration`` s (polyline at ``rate_hz``)."""
    t = np.linspace(0.0, duration, max(2, int(np.ceil(duration * rate_hz)) + 1))
    return float(np.linalg.norm(np.diff(traj.position(t), axis=0), axis=1).sum())


def _grid(rate_hz: float, duration: float) -> np.ndarray:
    return np.arange(int(np.floor(duration * rate_hz + 1e-9)) + 1) / rate_hz


def simulate_flight(
    trajectory: str = "circle",
    seed: int = 0,
    camera_noise: bool = False,
    duration: float | None = None,
    config: FlightConfig = FlightConfig(),
) -> FlightLog:
    """Simulate a flight along a registered shape (``TRAJECTORIES``).

    ``duration`` (s) cuts the flight short (``None``: the whole shape, about
    10-26 s); it may not exceed the shape's duration.
    """
    traj = make_trajectory(trajectory, seed=seed, config=config.trajectory)
    if duration is None:
        duration = traj.duration
    if not 0 < duration <= traj.duration + 1e-9:
        raise InputError(f"duration must lie in (0, {traj.duration:.2f}] s for trajectory {trajectory!r}, got {duration}")
    cam = config.camera
    cam_t = _grid(cam.rate_hz, duration)
    imu_t = _grid(config.imu.rate_hz, duration)
    range_t = _grid(config.sonar.rate_hz, duration)
    gt_t = _grid(config.gt_rate_hz, duration)
    imu = simulate_imu(traj, imu_t, config.imu, np.random.default_rng([seed, 11]))
    range_m = simulate_sonar(traj, range_t, config.sonar, np.random.default_rng([seed, 13]))
    texture = build_texture(config.texture)
    renderer = FrameRenderer(
        traj, texture, cam, DOWNWARD_B_T_C, cam_t, config.camera_noise if camera_noise else None, seed, config.frame_cache
    )
    gt_rot = traj.rotation(gt_t)
    quat = gt_rot.as_quat(scalar_first=True)
    quat *= np.where(quat[:, :1] < 0, -1.0, 1.0)  # w >= 0
    meta = {
        "simulated": True,
        "trajectory": trajectory,
        "seed": seed,
        "camera_noise": camera_noise,
        "length_m": traj.length_m if duration >= traj.duration - 1e-9 else flown_length(traj, duration),  # what was flown
        "full_length_m": traj.length_m,
        "paper_length_m": TRAJECTORIES.get(trajectory).paper_length_m,
        "full_duration_s": traj.duration,
        "rates_hz": {"cam": cam.rate_hz, "imu": config.imu.rate_hz, "range": config.sonar.rate_hz, "gt": config.gt_rate_hz},
        "mag_unit": "uT",
        "config": dataclasses.asdict(config),
        # extra ground truth (EuRoC state_groundtruth_estimate0 columns)
        "gt_vel": traj.velocity(gt_t),
        "gt_gyro_bias": np.stack([np.interp(gt_t, imu_t, imu.gyro_bias[:, k]) for k in range(3)], axis=1),
        "gt_accel_bias": np.stack([np.interp(gt_t, imu_t, imu.accel_bias[:, k]) for k in range(3)], axis=1),
        "trajectory_model": traj,
        "renderer": renderer,
    }
    log.info("simulated %s: %.1f s, %d frames, %d IMU samples", trajectory, duration, len(cam_t), len(imu_t))
    return FlightLog(
        name=f"sim-{trajectory}-seed{seed}",
        cam_t=cam_t,
        load_frame=renderer,
        K=cam.K,
        B_T_C=DOWNWARD_B_T_C.copy(),
        imu_t=imu_t,
        gyro=imu.gyro,
        accel=imu.accel,
        mag=imu.mag,
        range_t=range_t,
        range_m=range_m,
        gt_t=gt_t,
        gt_pos=traj.position(gt_t),
        gt_quat=quat,
        image_size=(cam.width, cam.height),
        meta=meta,
    )
