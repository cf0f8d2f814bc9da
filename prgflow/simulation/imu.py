"""A 9-DoF IMU (gyroscope, accelerometer, magnetometer) sampled from a true trajectory.

Noise model of Kalibr's IMU noise model (wiki "IMU-Noise-Model", eq. 1-6): for
each axis, ``measured = true + bias + white``; the discrete white noise has
``sigma_d = sigma_c * sqrt(rate)`` and the bias performs a random walk with
steps ``sigma_bd = sigma_bc * sqrt(dt)``.  The continuous densities default to
an InvenSense MPU-6000-class consumer IMU (datasheet: gyro 0.005 deg/s/sqrt(Hz),
accel 400 ug/sqrt(Hz)); bias random walks are typical Kalibr values for such
parts.  The magnetometer reads a fixed world field (College Park, MD: about
52 uT, inclination 66 deg, declination -11 deg) rotated into the body.

Convention:
    world ``W`` x east, y north, z up; readings in body FLU coordinates; gyro
    rad/s, accel m/s^2 specific force (reads +9.81 z when level and still),
    mag micro-tesla.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from prgflow.errors import ConfigError
from prgflow.simulation.trajectories import Trajectory


def field_enu(total_uT: float, inclination_deg: float, declination_deg: float) -> tuple[float, float, float]:
    """World magnetic field in ENU from total intensity, inclination (down positive) and declination (east of north)."""
    inc, dec = np.deg2rad(inclination_deg), np.deg2rad(declination_deg)
    horizontal = total_uT * np.cos(inc)
    return (float(horizontal * np.sin(dec)), float(horizontal * np.cos(dec)), float(-total_uT * np.sin(inc)))


@dataclass(frozen=True)
class ImuConfig:
    rate_hz: float = 200.0
    gyro_noise_density: float = 8.7e-5  # rad/s/sqrt(Hz) (0.005 deg/s/sqrt(Hz))
    gyro_bias_walk: float = 2.0e-5  # rad/s^2/sqrt(Hz)
    gyro_bias_init: float = 0.005  # rad/s, sigma of the turn-on bias
    accel_noise_density: float = 3.9e-3  # m/s^2/sqrt(Hz) (400 ug/sqrt(Hz))
    accel_bias_walk: float = 3.0e-3  # m/s^3/sqrt(Hz)
    accel_bias_init: float = 0.05  # m/s^2
    mag_noise: float = 0.3  # uT per sample
    mag_field_world_uT: tuple[float, float, float] = field(default_factory=lambda: field_enu(52.0, 66.0, -11.0))
    noise: bool = True  # False: ideal readings (tests)

    def __post_init__(self) -> None:
        if self.rate_hz <= 0:
            raise ConfigError(f"IMU rate must be positive, got {self.rate_hz} Hz")


@dataclass
class ImuSamples:
    t: np.ndarray  # [M]
    gyro: np.ndarray  # [M, 3] rad/s
    accel: np.ndarray  # [M, 3] m/s^2
    mag: np.ndarray  # [M, 3] uT
    gyro_bias: np.ndarray  # [M, 3] true bias at each sample
    accel_bias: np.ndarray  # [M, 3]


def _bias_walk(rng: np.random.Generator, n: int, init_sigma: float, walk: float, dt: float) -> np.ndarray:
    b0 = rng.normal(0.0, init_sigma, 3)
    steps = rng.normal(0.0, walk * np.sqrt(dt), (n, 3))
    steps[0] = 0.0
    return b0 + np.cumsum(steps, axis=0)


def simulate_imu(traj: Trajectory, t: np.ndarray, cfg: ImuConfig, rng: np.random.Generator) -> ImuSamples:
    """IMU readings at times ``t`` (seconds), seeded through ``rng``."""
    t = np.asarray(t, dtype=np.float64)
    gyro = traj.angular_velocity(t)
    accel = traj.specific_force(t)
    mag = traj.rotation(t).inv().apply(np.asarray(cfg.mag_field_world_uT))
    n = len(t)
    if not cfg.noise:
        zero = np.zeros((n, 3))
        return ImuSamples(t, gyro, accel, mag, zero, zero.copy())
    dt = 1.0 / cfg.rate_hz
    bg = _bias_walk(rng, n, cfg.gyro_bias_init, cfg.gyro_bias_walk, dt)
    ba = _bias_walk(rng, n, cfg.accel_bias_init, cfg.accel_bias_walk, dt)
    sqrt_rate = np.sqrt(cfg.rate_hz)
    gyro = gyro + bg + rng.normal(0.0, cfg.gyro_noise_density * sqrt_rate, (n, 3))
    accel = accel + ba + rng.normal(0.0, cfg.accel_noise_density * sqrt_rate, (n, 3))
    mag = mag + rng.normal(0.0, cfg.mag_noise, (n, 3))
    return ImuSamples(t, gyro, accel, mag, bg, ba)
