"""Trajectory alignment (Zhang & Scaramuzza, IROS 2018), pure NumPy.

Reference: Z. Zhang, D. Scaramuzza, "A Tutorial on Quantitative Trajectory
Evaluation for Visual(-Inertial) Odometry", IROS 2018, Table I: the
unobservable DoF of each system fix the alignment; for visual-inertial
odometry (gravity observable) it is position + yaw (4 DoF).  Closed forms from
S. Umeyama, "Least-squares estimation of transformation parameters between two
point patterns", TPAMI 1991 (eqs. 38-42 below).

Convention:
    ``align(est, gt)`` returns ``(s, R, t)`` with ``gt ~ s R est + t`` for
    matched ``[N, 3]`` positions in metres; :func:`apply_alignment` applies it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from prgflow.errors import InputError
from prgflow.registry import Registry


@dataclass(frozen=True)
class Alignment:
    scale: float
    R: np.ndarray  # [3, 3]
    t: np.ndarray  # [3]
    method: str

    def apply(self, points: np.ndarray) -> np.ndarray:
        return self.scale * np.asarray(points, float) @ self.R.T + self.t


def _check(est: np.ndarray, gt: np.ndarray, min_points: int) -> tuple[np.ndarray, np.ndarray]:
    est = np.asarray(est, float)
    gt = np.asarray(gt, float)
    if est.shape != gt.shape or est.ndim != 2 or est.shape[1] != 3:
        raise InputError(f"alignment needs matched [N, 3] positions, got {est.shape} and {gt.shape}")
    if len(est) < min_points:
        raise InputError(f"alignment needs at least {min_points} matched poses, got {len(est)}")
    if not (np.isfinite(est).all() and np.isfinite(gt).all()):
        raise InputError("alignment got NaN/inf positions; drop unmatched poses first")
    return est, gt


def umeyama(est: np.ndarray, gt: np.ndarray, with_scale: bool) -> tuple[float, np.ndarray, np.ndarray]:
    """Least-squares ``(s, R, t)`` minimising ``sum |gt - (s R est + t)|^2`` (Umeyama 1991)."""
    mu_e, mu_g = est.mean(0), gt.mean(0)
    e, g = est - mu_e, gt - mu_g
    sigma = g.T @ e / len(est)  # (eq. 38) cross-covariance
    U, d, Vt = np.linalg.svd(sigma)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:  # (eq. 39) keep a proper rotation
        S[2, 2] = -1
    R = U @ S @ Vt  # (eq. 40)
    var_e = (e**2).sum() / len(est)
    s = float(np.trace(np.diag(d) @ S) / var_e) if with_scale else 1.0  # (eq. 42)
    t = mu_g - s * R @ mu_e  # (eq. 41)
    return s, R, t


def _posyaw(est: np.ndarray, gt: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    # rotation about z only: maximise sum g_xy . Rz(theta) e_xy over centred points
    mu_e, mu_g = est.mean(0), gt.mean(0)
    e, g = est - mu_e, gt - mu_g
    theta = np.arctan2(np.sum(e[:, 0] * g[:, 1] - e[:, 1] * g[:, 0]), np.sum(e[:, 0] * g[:, 0] + e[:, 1] * g[:, 1]))
    c, s = np.cos(theta), np.sin(theta)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return 1.0, R, mu_g - R @ mu_e


ALIGNERS: Registry[tuple[int, Callable[[np.ndarray, np.ndarray], tuple[float, np.ndarray, np.ndarray]]]] = Registry(
    "alignment"
)
ALIGNERS.add("posyaw", (2, _posyaw))
ALIGNERS.add("se3", (3, lambda e, g: umeyama(e, g, with_scale=False)))
ALIGNERS.add("sim3", (3, lambda e, g: umeyama(e, g, with_scale=True)))
ALIGNERS.add("none", (1, lambda e, g: (1.0, np.eye(3), np.zeros(3))))


def align(est: np.ndarray, gt: np.ndarray, method: str = "posyaw") -> Alignment:
    """Align estimated positions onto ground truth: ``posyaw`` (VIO default), ``se3``, ``sim3``, ``none``."""
    min_points, fn = ALIGNERS.get(method)
    est, gt = _check(est, gt, min_points)
    s, R, t = fn(est, gt)
    return Alignment(scale=float(s), R=R, t=np.asarray(t, float), method=method)
