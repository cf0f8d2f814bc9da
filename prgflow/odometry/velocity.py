"""Pseudo-similarity between de-rotated frames -> metric camera displacement (PX4Flow-style scaling).

Convention:
    ``h = [s, tx, ty]`` in the network's label units (crop-normalised, see
    :mod:`prgflow.odometry.derotate`): patch points move as
    ``x2 = (1 + s) x1 + t`` about the patch centre (the principal point).
    ``d_C`` is the camera displacement from frame 0 to frame 1 written in
    frame-1 camera coordinates (x right, y down, z along the optical axis),
    ``Z`` the depth of the ground along frame 1's optical axis.

Derivation (pinhole, ground plane at depth ``Z`` after de-rotation): a ground
point ``X`` seen at ``X - d`` moves in pixels, about the principal point, as
``u1 = (Z0 / Z1) u0 - f d_x / Z1`` with ``Z0 = Z1 + d_z``.  So

    1 + s = Z0 / Z1                          ->  d_z = s * Z1
    150 * downscale * t_x = -f_x d_x / Z1    ->  d_x = -(150 * downscale * t_x / f_x) * Z1

the PX4Flow scaling ``v = -flow_px / f * altitude / dt`` (Honegger et al.,
ICRA 2013, Sec. III) with the zoom giving the vertical part (PRGFlow, Sec. V).
"""

from __future__ import annotations

import numpy as np

from prgflow.errors import InputError
from prgflow.odometry.derotate import LABEL_PX


def _check(h: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    h = np.asarray(h, float)
    depth = np.asarray(depth, float)
    if h.ndim != 2 or h.shape[1] != 3:
        raise InputError(f"warps must be [N, 3] (s, tx, ty), got {h.shape}")
    if depth.shape != (len(h),):
        raise InputError(f"need one depth per warp: {len(h)} warps, depth shape {depth.shape}")
    return h, depth


def displacement_from_warp(h: np.ndarray, K: np.ndarray, depth: np.ndarray, downscale: int) -> np.ndarray:
    """``[N, 3]`` label warps + ``[N]`` depths (m) -> ``[N, 3]`` camera displacements ``d_C`` (m)."""
    h, depth = _check(h, depth)
    px = LABEL_PX * downscale  # frame pixels per label unit
    return np.stack(
        [-(px * h[:, 1] / K[0, 0]) * depth, -(px * h[:, 2] / K[1, 1]) * depth, h[:, 0] * depth], axis=1
    )


def warp_from_displacement(d_C: np.ndarray, K: np.ndarray, depth: np.ndarray, downscale: int) -> np.ndarray:
    """Inverse of :func:`displacement_from_warp` (used by tests and the oracle)."""
    d_C, depth = _check(d_C, depth)
    px = LABEL_PX * downscale
    return np.stack([d_C[:, 2] / depth, -d_C[:, 0] * K[0, 0] / (px * depth), -d_C[:, 1] * K[1, 1] / (px * depth)], axis=1)


def depth_along_axis(
    range_m: np.ndarray, W_R_B: np.ndarray, W_R_C: np.ndarray, B_t_C: np.ndarray = np.zeros(3)
) -> np.ndarray:
    """Depth of a flat floor along the optical axis from a range measured along body -z.

    Body height above the floor ``h = r * cos(tilt) = r * (W_R_B)[2, 2]``, the
    camera centre sits ``(W_R_B B_t_C)_z`` above the body origin, and the optical
    axis ``o = W_R_C[:, 2]`` reaches the floor after ``h_C / (-o_z)`` (the
    "adjusted altitude" of PRGFlow Sec. V).
    """
    r = np.asarray(range_m, float)
    W_R_B = np.asarray(W_R_B, float)
    height_cam = r * W_R_B[..., 2, 2] + (W_R_B @ np.asarray(B_t_C, float))[..., 2]
    down_cam = -np.asarray(W_R_C)[..., 2, 2]
    if np.any(down_cam <= 0.05):
        raise InputError("the camera does not look down at the floor (optical axis within 3 deg of horizontal or above)")
    return height_cam / down_cam
