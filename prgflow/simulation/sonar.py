"""A down-facing sonar altimeter: range along body -z to the ground plane.

The ray from the body origin ``p`` along ``d = -W_R_B e_z`` meets ``Z = 0`` at
``r = p_z / (W_R_B)_{zz}`` (the slant range grows as ``1 / cos(tilt)``).  The
reading adds Gaussian noise (a constant plus a share of the range), sometimes
an outlier (a spurious echo, uniform in the valid range), and is NaN when the
echo is lost (dropout) or the ground lies outside ``[min_range, max_range]``.

Convention:
    metres; world z up, ground at ``Z = 0``; NaN = no reading (FlightLog).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prgflow.errors import ConfigError
from prgflow.simulation.trajectories import Trajectory


@dataclass(frozen=True)
class SonarConfig:
    rate_hz: float = 20.0
    noise_m: float = 0.01
    noise_rel: float = 0.005  # sigma grows by 0.5 % of the range
    outlier_prob: float = 0.02
    dropout_prob: float = 0.03
    min_range_m: float = 0.2
    max_range_m: float = 5.0
    noise: bool = True  # False: ideal readings (still NaN outside the valid range)

    def __post_init__(self) -> None:
        if self.rate_hz <= 0 or not 0 <= self.min_range_m < self.max_range_m:
            raise ConfigError("sonar rate must be positive and 0 <= min_range_m < max_range_m")
        if not (0 <= self.outlier_prob <= 1 and 0 <= self.dropout_prob <= 1):
            raise ConfigError("sonar outlier_prob and dropout_prob must lie in [0, 1]")


def true_range(traj: Trajectory, t: np.ndarray) -> np.ndarray:
    """Noise-free slant range along body -z (inf when the ray does not hit the ground)."""
    p = traj.position(t)
    r_zz = traj.rotation(t).as_matrix()[:, 2, 2]
    with np.errstate(divide="ignore"):
        return np.where(r_zz > 1e-6, p[:, 2] / np.maximum(r_zz, 1e-6), np.inf)


def simulate_sonar(traj: Trajectory, t: np.ndarray, cfg: SonarConfig, rng: np.random.Generator) -> np.ndarray:
    """Sonar readings at times ``t`` (metres, NaN = none)."""
    r = true_range(traj, np.asarray(t, dtype=np.float64))
    if cfg.noise:
        n = len(r)
        r = r + rng.normal(0.0, 1.0, n) * (cfg.noise_m + cfg.noise_rel * np.where(np.isfinite(r), r, 0.0))
        outlier = rng.uniform(size=n) < cfg.outlier_prob
        r = np.where(outlier, rng.uniform(cfg.min_range_m, cfg.max_range_m, n), r)
        r = np.where(rng.uniform(size=n) < cfg.dropout_prob, np.nan, r)
    return np.where((r >= cfg.min_range_m) & (r <= cfg.max_range_m), r, np.nan)
