"""Multi-frame fusion: an error-state Kalman filter (ESKF) of position, velocity and
accelerometer bias, driven by the IMU and corrected by the visual displacement of
each frame pair and by the altimeter.  Pure NumPy (no I/O); an option of the
pipeline (``PipelineConfig(fusion="eskf")``, ``prgflow fly --fusion eskf``) that
replaces plain dead-reckoning of the visual velocities.

Reference for the equations: J. Solà, "Quaternion kinematics for the error-state
Kalman filter", arXiv:1711.02508, 2017 -- Sec. 5.4 (system kinematics in discrete
time: nominal state, error state, its Jacobian and the perturbation impulses
``V_i = sigma_an^2 dt^2 I`` with the per-sample ``sigma_an = density / sqrt(dt)``,
i.e. ``density^2 dt I``, and ``A_i = sigma_aw^2 dt I``) and Sec. 6.1-6.3
(observation of the error state, Joseph-form covariance update, injection into the
nominal state, reset).  Stochastic cloning of the position for a relative
measurement: S. I. Roumeliotis and J. W. Burdick, "Stochastic cloning: a
generalized framework for processing relative state measurements", ICRA 2002.

Design (loosely coupled, and why):
    The attitude is *not* a filter state: it is taken from the Madgwick filter
    that the pipeline already ran (and refined with the flow's acceleration,
    :mod:`prgflow.odometry.refine`).  The visual measurement is itself computed
    with that attitude (de-rotation and the body-to-world rotation of the
    displacement), so estimating attitude here would need a tightly coupled
    filter on the warps; this one stays small (12 states, no trigonometry, a
    few 12 x 12 products per IMU sample: fits a flight controller) and cannot
    disturb the attitude the rest of the pipeline uses.  The price: attitude
    errors are not corrected here, and a tilt error ``dtheta`` leaks gravity
    into the horizontal acceleration (``g dtheta``, 0.17 m/s^2 per degree).  It
    is modelled as extra velocity process noise (``attitude_sigma_rad``,
    ``attitude_corr_s``); slowly varying leakage is also absorbed by the bias.
    With no attitude in the state every component of the error is additive, so
    this error-state filter's estimate equals that of a total-state linear
    Kalman filter on ``(p, v, b_a)``; the error-state form (explicit ``F``,
    ``Q``, ``H``, ``R``, injection and reset) is kept so that a tightly coupled
    version can add ``dtheta`` locally.

State (nominal):
    ``p`` world position of the body origin (m), ``v`` world velocity (m/s),
    ``b_a`` accelerometer bias (m/s^2, body), and ``c``, a clone of ``p`` taken
    at the previous frame time.  Error state ``dx = [dp, dv, db_a, dc]`` (12).

Propagation (at the IMU rate, Solà Sec. 5.4.1 with the attitude given):
    ``a_W = W_R_B (f_B - b_a) + g``,  ``g = (0, 0, -9.81)``;  with ``a_W``
    linearly interpolated between IMU samples (trapezoid over each interval):
    ``p += v dt + a_W dt^2 / 2``, ``v += a_W dt``; ``b_a``, ``c`` constant.
    Error transition (Solà Sec. 5.4.3 without the ``dtheta`` row and column, plus
    the second-order term of ``dp``)::

        F = [[I, I dt, -R dt^2/2, 0],      Q = diag(0, (s_an^2 + s_att^2) dt I,
             [0, I,    -R dt,     0],                 s_aw^2 dt I, 0)
             [0, 0,     I,        0],
             [0, 0,     0,        I]]

Visual measurement (stochastic cloning -- the choice, and why):
    A frame pair ``(t_i, t_{i+1})`` gives the body's world displacement
    ``d_i = v_i (t_{i+1} - t_i)`` (``OdometryResult.vel`` is that displacement's
    average velocity).  It is an average over the pair, not the velocity at
    either end, so it is used as what it is: a relative measurement between the
    position now and the clone of the position at ``t_i``:
    ``z = d_i = p - c + n``, ``H = [I, 0, 0, -I]``, ``R = diag(sigma_d / w)^2``,
    ``sigma_d = vis_vel_sigma * (t_{i+1} - t_i)``, ``w`` the pair's confidence.
    Where ``use_z`` is False (the pipeline's default wherever the altimeter is
    known: the zoom is the flow's weakest output) only the two horizontal rows
    are used.
    Unlike an average-velocity measurement on ``v`` it needs no assumption on
    how the velocity varied inside the pair, and the IMU supplies exactly that.
    After the updates at ``t_{i+1}`` the clone is reset to ``p``
    (``P <- J P J^T``, ``J`` copies the ``dp`` rows into ``dc``).

Altimeter measurement:
    ``z = h = r cos(tilt)`` (the gated range times ``(W_R_B)_zz``, what the
    dead-reckoning uses), ``H = [e_z^T, 0, 0, 0]``, ``R = altimeter_sigma^2``.

Robustness:
    confidence ``w < min_confidence`` (0 for failed pairs): no update; else the
    noise is ``sigma / w``.  Each update passes a chi-square gate on the
    Mahalanobis distance ``y^T S^-1 y`` (``gate_prob`` quantile of chi-square
    with 3, 2 or 1 dof, the measurement's size);
    after ``max_rejects`` consecutive visual rejections the filter assumes it
    has diverged, resets its velocity and bias covariance to the initial values
    and accepts the next visual measurement ungated.

Conventions (:mod:`prgflow.flightlog`): world z up, gravity ``-9.81 e_z``; body
FLU; ``W_R_B`` body-to-world; accelerometer = specific force in the body frame
(reads ``+9.81 e_z`` level and still); times in seconds, one clock.  The world
frame is the attitude filter's (its yaw may differ from a log's by a constant).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import chi2

from prgflow.errors import ConfigError, InputError
from prgflow.odometry.quaternion import quat_to_matrix

GRAVITY_W = np.array([0.0, 0.0, -9.81])  # m/s^2, world z up
FUSIONS = ("none", "eskf")

# error-state layout
_P, _V, _B, _C = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
_NX = 12


@dataclass(frozen=True)
class FusionConfig:
    """Noise model of the ESKF.  Sensor defaults are the simulated IMU's
    (:class:`prgflow.simulation.imu.ImuConfig`: MPU-6000-class accelerometer)."""

    accel_noise_density: float = 3.9e-3  # m/s^2/sqrt(Hz), white accelerometer noise (ImuConfig)
    accel_bias_walk: float = 3.0e-3  # m/s^3/sqrt(Hz), bias random walk (ImuConfig)
    accel_bias_sigma0: float = 0.05  # m/s^2, prior sigma of the turn-on bias (ImuConfig.accel_bias_init)
    # attitude error of the (refined) Madgwick estimate, seen as gravity leaking into a_W:
    # a first-order Gauss-Markov error of sigma g*attitude_sigma_rad and correlation time
    # attitude_corr_s has the low-frequency density g*sigma*sqrt(2 tau), added to the accel noise.
    # 0.012 rad (0.7 deg): median tilt error of the refined filter on the simulated circle with exact
    # flow (1.2 deg with the shipped network's flow, whose acceleration the refinement uses).
    attitude_sigma_rad: float = 0.012
    attitude_corr_s: float = 1.0
    # sigma of one pair's average visual velocity, per world axis (x, y horizontal; z from the zoom), m/s
    vis_vel_sigma: tuple[float, float, float] = (0.05, 0.05, 0.08)
    altimeter_sigma: float = 0.02  # m, gated sonar height (sonar: 1 cm + 0.5 % of the range)
    init_vel_sigma: float = 1.0  # m/s, prior on the initial velocity (0 m/s assumed)
    min_confidence: float = 0.05  # pairs below are skipped; above, sigma / confidence
    gate_prob: float = 0.999  # chi-square quantile of the innovation gate; 1.0 = no gate
    max_rejects: int = 5  # consecutive visual rejections (~0.2 s of pairs) before the filter re-opens its velocity

    def __post_init__(self) -> None:
        positive = {
            "accel_noise_density": self.accel_noise_density, "accel_bias_walk": self.accel_bias_walk,
            "accel_bias_sigma0": self.accel_bias_sigma0, "altimeter_sigma": self.altimeter_sigma,
            "init_vel_sigma": self.init_vel_sigma, "attitude_corr_s": self.attitude_corr_s,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"fusion {name} must be a positive number, got {value}")
        if not (math.isfinite(self.attitude_sigma_rad) and self.attitude_sigma_rad >= 0):
            raise ConfigError(f"fusion attitude_sigma_rad must be >= 0, got {self.attitude_sigma_rad}")
        if len(self.vis_vel_sigma) != 3 or not all(math.isfinite(s) and s > 0 for s in self.vis_vel_sigma):
            raise ConfigError(f"fusion vis_vel_sigma must be three positive m/s values (x, y, z), got {self.vis_vel_sigma}")
        if not 0 < self.min_confidence <= 1:
            raise ConfigError(f"fusion min_confidence must lie in (0, 1], got {self.min_confidence}")
        if not 0 < self.gate_prob <= 1:
            raise ConfigError(f"fusion gate_prob must lie in (0, 1] (1 = no gate), got {self.gate_prob}")
        if self.max_rejects < 1:
            raise ConfigError(f"fusion max_rejects must be >= 1, got {self.max_rejects}")

    @classmethod
    def from_dict(cls, values: dict) -> FusionConfig:
        """A config from ``{field: value}`` (e.g. a JSON file of your sensors); unknown fields are a ConfigError."""
        if not isinstance(values, dict):
            raise ConfigError(f"a fusion config must be a mapping of field names to values, got {type(values).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ConfigError(f"unknown fusion config field(s) {unknown}; known: {sorted(names)}")
        return cls(**{k: _field_value(k, v, getattr(cls, k)) for k, v in values.items()})

    @property
    def velocity_noise_density(self) -> float:
        """m/s^2/sqrt(Hz): accelerometer white noise and attitude leakage together."""
        att = 9.81 * self.attitude_sigma_rad * math.sqrt(2.0 * self.attitude_corr_s)
        return math.sqrt(self.accel_noise_density**2 + att**2)


def _field_value(name: str, value: Any, default: Any) -> Any:
    """``value`` as the type of field ``name`` (the type of its ``default``); ConfigError naming the field."""
    def number(v: Any) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)) or not all(number(v) for v in value):
            raise ConfigError(f"bad value in the fusion config: {name} {value!r} is not a list of numbers, e.g. {list(default)}")
        return tuple(float(v) for v in value)
    if isinstance(default, int):
        if not number(value) or value != int(value):
            raise ConfigError(f"bad value in the fusion config: {name} {value!r} is not a whole number, e.g. {default}")
        return int(value)
    if not number(value):
        raise ConfigError(f"bad value in the fusion config: {name} {value!r} is not a number, e.g. {default}")
    return float(value)


@dataclass
class FusionResult:
    pos: np.ndarray  # [N, 3] world position at the frame times (posterior), m
    pos_cov: np.ndarray  # [N, 3, 3] its covariance, m^2
    vel: np.ndarray  # [N, 3] world velocity at the frame times, m/s
    accel_bias: np.ndarray  # [N, 3] estimated accelerometer bias (body), m/s^2
    vis_used: np.ndarray  # [N - 1] bool: the pair's displacement updated the filter
    vis_rejected: np.ndarray  # [N - 1] bool: rejected by the innovation gate
    vis_skipped: np.ndarray  # [N - 1] bool: confidence below min_confidence (or failed)
    alt_used: np.ndarray  # [N] bool: the altimeter height updated the filter
    alt_rejected: np.ndarray  # [N] bool
    resets: int  # times the filter re-opened its velocity after max_rejects rejections


def eskf_fuse(
    t: np.ndarray,
    displacements: np.ndarray,
    confidence: np.ndarray,
    heights: np.ndarray,
    imu_t: np.ndarray,
    accel_B: np.ndarray,
    W_R_B_imu: np.ndarray,
    p0: np.ndarray,
    config: FusionConfig = FusionConfig(),
    use_z: np.ndarray | None = None,
) -> FusionResult:
    """Fuse IMU, visual displacements and altimeter heights into positions at the frame times.

    Args:
        t: ``[N]`` frame times (s), increasing.
        displacements: ``[N-1, 3]`` world displacement of the body origin over each
            pair ``(t_i, t_{i+1})`` (m); rows with NaN are skipped.
        confidence: ``[N-1]`` in ``[0, 1]``; below ``min_confidence`` the pair is skipped.
        heights: ``[N]`` body height above the floor (world z, m) at the frame times; NaN = unknown.
        imu_t: ``[M]`` IMU times (s), increasing; outside their span the first/last sample is held.
        accel_B: ``[M, 3]`` specific force in the body frame (m/s^2).
        W_R_B_imu: ``[M, 3, 3]`` attitude at the IMU times (body to world).
        p0: ``[3]`` world position at ``t[0]`` (the start of the dead-reckoned track).
        use_z: ``[N-1]`` bool, whether a pair's vertical displacement (the zoom) is used;
            None = all.  Where False only the horizontal displacement is measured.
    """
    t, d, w, h, imu_t, f_B, R_imu, p0 = _check(t, displacements, confidence, heights, imu_t, accel_B, W_R_B_imu, p0)
    n = len(t)
    use_z = np.ones(n - 1, bool) if use_z is None else np.asarray(use_z, bool)
    if use_z.shape != (n - 1,):
        raise InputError(f"use_z must be [N-1] = [{n - 1}] booleans, got {use_z.shape}")
    cfg = config
    Rf_imu = np.einsum("mij,mj->mi", R_imu, f_B)  # W_R_B f_B at the samples

    gate = {dof: float(chi2.ppf(cfg.gate_prob, dof)) if cfg.gate_prob < 1 else np.inf for dof in (1, 2, 3)}

    q_v = cfg.velocity_noise_density**2  # (m/s^2)^2 / Hz
    q_b = cfg.accel_bias_walk**2
    sig_v0 = np.asarray(cfg.vis_vel_sigma, float)
    I3 = np.eye(3)

    # nominal state and error covariance
    p, v, b = p0.copy(), np.zeros(3), np.zeros(3)
    c = p.copy()
    P = np.zeros((_NX, _NX))
    P[_V, _V] = cfg.init_vel_sigma**2 * I3
    P[_B, _B] = cfg.accel_bias_sigma0**2 * I3

    out_p, out_P = np.zeros((n, 3)), np.zeros((n, 3, 3))
    out_v, out_b = np.zeros((n, 3)), np.zeros((n, 3))
    vis_used, vis_rej = np.zeros(n - 1, bool), np.zeros(n - 1, bool)
    vis_skip = ~(np.isfinite(d).all(axis=1) & (w >= cfg.min_confidence))
    alt_used, alt_rej = np.zeros(n, bool), np.zeros(n, bool)
    rejects, resets = 0, 0

    def update(H: np.ndarray, y: np.ndarray, Rm: np.ndarray, threshold: float) -> bool:
        """Kalman update of the error state (Solà Sec. 6.1), injection (6.2), reset (6.3, G = I here)."""
        nonlocal p, v, b, c, P
        S = H @ P @ H.T + Rm
        if float(y @ np.linalg.solve(S, y)) > threshold:
            return False
        K = np.linalg.solve(S, H @ P).T  # P H^T S^-1 (S, P symmetric)
        dx = K @ y
        A = np.eye(_NX) - K @ H
        P = A @ P @ A.T + K @ Rm @ K.T  # Joseph form
        P = 0.5 * (P + P.T)
        p, v, b, c = p + dx[_P], v + dx[_V], b + dx[_B], c + dx[_C]
        return True

    H_alt = np.zeros((1, _NX))
    H_alt[0, 2] = 1.0
    H_vis = np.zeros((3, _NX))
    H_vis[:, _P], H_vis[:, _C] = I3, -I3
    J_clone = np.eye(_NX)
    J_clone[_C, :] = 0.0
    J_clone[_C, _P] = I3

    def measure_altitude(i: int) -> None:
        if np.isfinite(h[i]):
            ok = update(H_alt, np.array([h[i] - p[2]]), np.array([[cfg.altimeter_sigma**2]]), gate[1])
            alt_used[i], alt_rej[i] = ok, not ok

    def record(i: int) -> None:
        out_p[i], out_P[i], out_v[i], out_b[i] = p, P[_P, _P], v, b

    # one timeline of frame times and the IMU samples between them; the attitude and the
    # world specific force R f are linearly interpolated onto it, averaged over each step
    taus = np.union1d(t, imu_t[(imu_t > t[0]) & (imu_t < t[-1])])
    at_frame = np.searchsorted(taus, t)
    Rf_tau = np.stack([np.interp(taus, imu_t, Rf_imu[:, j]) for j in range(3)], axis=1)
    R_tau = np.stack([np.interp(taus, imu_t, R_imu[:, i, j]) for i in range(3) for j in range(3)], axis=1).reshape(-1, 3, 3)
    step_dt = np.diff(taus)
    step_R = 0.5 * (R_tau[1:] + R_tau[:-1])
    step_a0 = 0.5 * (Rf_tau[1:] + Rf_tau[:-1]) + GRAVITY_W  # trapezoid of R f + g; minus R b per step below
    F = np.eye(_NX)

    measure_altitude(0)
    record(0)
    for k in range(n - 1):
        # ---- propagate over [t_k, t_{k+1}] step by step (Solà Sec. 5.4.1 nominal, 5.4.3 error)
        for s in range(at_frame[k], at_frame[k + 1]):
            dt, Rm = step_dt[s], step_R[s]
            a = step_a0[s] - Rm @ b  # a_W = R (f - b) + g
            p = p + v * dt + 0.5 * a * dt * dt
            v = v + a * dt
            F[_P, _V] = I3 * dt
            F[_P, _B] = -0.5 * dt * dt * Rm
            F[_V, _B] = -dt * Rm
            P = F @ P @ F.T
            P[_V, _V] += q_v * dt * I3  # V_i
            P[_B, _B] += q_b * dt * I3  # A_i
        # ---- visual displacement over the pair: z = p - c (horizontal only where use_z is False)
        if not vis_skip[k]:
            dt_pair = t[k + 1] - t[k]
            axes = np.arange(3) if use_z[k] else np.arange(2)
            sd = sig_v0[axes] * dt_pair / min(1.0, float(w[k]))
            H = H_vis[axes]
            y = (d[k] - (p - c))[axes]
            forced = rejects >= cfg.max_rejects
            if forced:  # diverged: re-open velocity and bias, accept this one
                P[_V, :], P[:, _V], P[_B, :], P[:, _B] = 0.0, 0.0, 0.0, 0.0
                P[_V, _V] = cfg.init_vel_sigma**2 * I3
                P[_B, _B] = cfg.accel_bias_sigma0**2 * I3
                resets += 1
            ok = update(H, y, np.diag(sd**2), np.inf if forced else gate[len(axes)])
            vis_used[k], vis_rej[k] = ok, not ok
            rejects = 0 if ok else rejects + 1
        measure_altitude(k + 1)
        # ---- clone the position for the next pair
        c = p.copy()
        P = J_clone @ P @ J_clone.T
        record(k + 1)
    return FusionResult(out_p, out_P, out_v, out_b, vis_used, vis_rej, vis_skip, alt_used, alt_rej, resets)


def _check(
    t: np.ndarray, d: np.ndarray, w: np.ndarray, h: np.ndarray, imu_t: np.ndarray, f_B: np.ndarray,
    R_imu: np.ndarray, p0: np.ndarray,
) -> tuple[np.ndarray, ...]:
    t = np.asarray(t, float)
    d = np.asarray(d, float)
    w = np.asarray(w, float)
    h = np.asarray(h, float)
    imu_t = np.asarray(imu_t, float)
    f_B = np.asarray(f_B, float)
    R_imu = np.asarray(R_imu, float)
    p0 = np.asarray(p0, float)
    n, m = len(t), len(imu_t)
    if t.ndim != 1 or n < 2 or np.any(np.diff(t) <= 0):
        raise InputError(f"frame times must be a strictly increasing [N >= 2] array, got shape {t.shape}")
    if d.shape != (n - 1, 3):
        raise InputError(f"displacements must be [N-1, 3] = [{n - 1}, 3], got {d.shape}")
    if w.shape != (n - 1,):
        raise InputError(f"confidence must be [N-1] = [{n - 1}], got {w.shape}")
    if h.shape != (n,):
        raise InputError(f"heights must be [N] = [{n}] (NaN = unknown), got {h.shape}")
    if imu_t.ndim != 1 or m < 2 or np.any(np.diff(imu_t) <= 0):
        raise InputError(f"IMU times must be a strictly increasing [M >= 2] array, got shape {imu_t.shape}")
    if f_B.shape != (m, 3) or not np.isfinite(f_B).all():
        raise InputError(f"accelerometer must be finite [M, 3] = [{m}, 3], got {f_B.shape}")
    if R_imu.shape != (m, 3, 3) or not np.isfinite(R_imu).all():
        raise InputError(f"IMU-rate attitude must be finite [M, 3, 3] = [{m}, 3, 3], got {R_imu.shape}")
    if p0.shape != (3,) or not np.isfinite(p0).all():
        raise InputError(f"start position must be a finite [3] vector, got {p0}")
    return t, d, np.nan_to_num(w, nan=0.0), h, imu_t, f_B, R_imu, p0


