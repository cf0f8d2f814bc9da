"""Attitude refinement with the flow's own velocity (a loosely coupled second pass).

Why: on a multirotor the accelerometer measures thrust and drag, not gravity
alone, so Madgwick's gravity step (eq. 25) pulls the attitude towards level
whenever the vehicle accelerates; a few degrees of tilt error bend the
de-rotation and the dead-reckoned path.  The odometry's velocity gives the
linear acceleration ``a_W``; subtracting it from the specific force
(``f_B = R^T (a_W + g e_z)``, so ``R^T g e_z = f_B - R^T a_W``) gives the
filter a gravity-only reading for its second pass.  Re-cutting the patches is
not needed: a change ``R_old -> R_new`` of the de-rotation is itself an
infinite homography, composed onto the warp the estimator already returned.

Convention: as :mod:`prgflow.odometry.derotate` and
:mod:`prgflow.odometry.velocity`; ``a_W`` in m/s^2, world z up.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from prgflow.geometry.warps import get_warp
from prgflow.odometry.derotate import LABEL_PX, PatchGeometry, frame_from_patch, infinite_homography


def linear_acceleration(t_vel: np.ndarray, vel: np.ndarray, t_query: np.ndarray, smooth_s: float = 0.15) -> np.ndarray:
    """``[Q, 3]`` world acceleration: Gaussian-smoothed velocity (sigma ``smooth_s``), differentiated, interpolated."""
    dt = float(np.median(np.diff(t_vel)))
    v = gaussian_filter1d(np.nan_to_num(vel), sigma=max(smooth_s / dt, 1e-3), axis=0, mode="nearest")
    a = np.gradient(v, t_vel, axis=0)
    return np.stack([np.interp(t_query, t_vel, a[:, k]) for k in range(3)], axis=1)


def gravity_only_accel(accel_B: np.ndarray, W_R_B: np.ndarray, a_W: np.ndarray) -> np.ndarray:
    """Specific force minus the linear acceleration, in body coordinates: ``f_B - R^T a_W``."""
    return accel_B - np.einsum("nji,nj->ni", W_R_B, a_W)


def _label_from_patch(side: int) -> np.ndarray:
    c = (side - 1) / 2
    return np.array([[1 / LABEL_PX, 0, -c / LABEL_PX], [0, 1 / LABEL_PX, -c / LABEL_PX], [0, 0, 1.0]])


def rederotate_warps(
    h: np.ndarray, K: np.ndarray, geom: PatchGeometry, C1_R_C0_old: np.ndarray, C1_R_C0_new: np.ndarray
) -> np.ndarray:
    """Warps estimated on patches de-rotated with ``old``, re-expressed as if de-rotated with ``new``.

    A pixel ``q`` of the new patch 1 is the pixel ``A^-1 H_old H_new^-1 A q`` of
    the old one (``A`` = :func:`frame_from_patch`, ``H`` = infinite homographies),
    so ``H_h_new = H_h_old @ L (A^-1 H_old H_new^-1 A) L^-1`` in label units
    (``L`` maps patch px to label coordinates), projected back onto the
    pseudo-similarity family.
    """
    fam = get_warp("pseudo_similarity")
    A = frame_from_patch(K, geom)
    L = _label_from_patch(geom.side)
    M = np.linalg.inv(A) @ infinite_homography(K, C1_R_C0_old) @ np.linalg.inv(infinite_homography(K, C1_R_C0_new)) @ A
    M = L @ M @ np.linalg.inv(L)  # [N, 3, 3]
    ok = np.isfinite(h).all(axis=1)
    out = np.full_like(h, np.nan)
    out[ok] = fam.to_vector(fam.to_matrix(h[ok]) @ M[ok])
    return out
