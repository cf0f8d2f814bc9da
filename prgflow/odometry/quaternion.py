"""Unit quaternions (Hamilton, scalar first) and rotation matrices, pure NumPy.

Convention:
    ``q = (w, x, y, z)``, Hamilton product, ``a_q_b`` rotates b-coordinates into
    a: ``v_a = R(a_q_b) v_b`` with ``R`` from :func:`quat_to_matrix`.  Products
    compose like frames: ``a_q_c = a_q_b * b_q_c``.  All functions broadcast over
    leading axes ``[..., 4]`` / ``[..., 3, 3]``.
"""

from __future__ import annotations

import numpy as np


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p * q``."""
    pw, px, py, pz = np.moveaxis(np.asarray(p, dtype=np.float64), -1, 0)
    qw, qx, qy, qz = np.moveaxis(np.asarray(q, dtype=np.float64), -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalise(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """``[..., 4]`` unit quaternions -> ``[..., 3, 3]`` rotation matrices."""
    w, x, y, z = np.moveaxis(quat_normalise(q), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """``[..., 3, 3]`` rotations -> ``[..., 4]`` quaternions with ``w >= 0`` (Shepperd's method)."""
    R = np.asarray(R, dtype=np.float64)
    flat = R.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for i, m in enumerate(flat):
        tr = np.trace(m)
        # pick the largest of (w, x, y, z) to divide by, for numerical stability
        k = int(np.argmax([tr, m[0, 0], m[1, 1], m[2, 2]]))
        if k == 0:
            r = np.sqrt(1 + tr) * 2
            q = [0.25 * r, (m[2, 1] - m[1, 2]) / r, (m[0, 2] - m[2, 0]) / r, (m[1, 0] - m[0, 1]) / r]
        elif k == 1:
            r = np.sqrt(1 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
            q = [(m[2, 1] - m[1, 2]) / r, 0.25 * r, (m[0, 1] + m[1, 0]) / r, (m[0, 2] + m[2, 0]) / r]
        elif k == 2:
            r = np.sqrt(1 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
            q = [(m[0, 2] - m[2, 0]) / r, (m[0, 1] + m[1, 0]) / r, 0.25 * r, (m[1, 2] + m[2, 1]) / r]
        else:
            r = np.sqrt(1 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
            q = [(m[1, 0] - m[0, 1]) / r, (m[0, 2] + m[2, 0]) / r, (m[1, 2] + m[2, 1]) / r, 0.25 * r]
        out[i] = q
    out *= np.where(out[:, :1] < 0, -1.0, 1.0)
    return out.reshape(*R.shape[:-2], 4)


def quat_from_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    half = 0.5 * np.asarray(angle, dtype=np.float64)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def quat_angle_between(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Geodesic angle (rad) between orientations ``p`` and ``q``."""
    d = np.abs(np.sum(quat_normalise(p) * quat_normalise(q), axis=-1))
    return 2 * np.arccos(np.clip(d, 0.0, 1.0))


def quat_slerp(t_query: np.ndarray, t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Spherical interpolation of a quaternion series ``q[t]`` at ``t_query`` (clamped at the ends)."""
    t_query = np.clip(np.asarray(t_query, dtype=np.float64), t[0], t[-1])
    i = np.clip(np.searchsorted(t, t_query, side="right") - 1, 0, len(t) - 2)
    span = t[i + 1] - t[i]
    a = np.where(span > 0, (t_query - t[i]) / np.where(span > 0, span, 1), 0.0)
    q0, q1 = q[i], q[i + 1].copy()
    dot = np.sum(q0 * q1, axis=-1)
    q1[dot < 0] *= -1  # shortest path
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    small = theta < 1e-8
    sin_t = np.where(small, 1.0, np.sin(theta))
    w0 = np.where(small, 1 - a, np.sin((1 - a) * theta) / sin_t)
    w1 = np.where(small, a, np.sin(a * theta) / sin_t)
    return quat_normalise(w0[:, None] * q0 + w1[:, None] * q1)


def yaw_of_matrix(R: np.ndarray) -> np.ndarray:
    """Heading angle about world z of a body-to-world rotation (atan2 of the rotated body x)."""
    return np.arctan2(R[..., 1, 0], R[..., 0, 0])


def rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
