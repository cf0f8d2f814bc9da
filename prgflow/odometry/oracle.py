"""The ground-truth oracle: the warp a perfect estimator would return for a patch pair.

It knows the true camera poses and the floor plane, so it maps a grid of
patch-1 pixels through exactly the sampling the pipeline used (including the
pipeline's *estimated* de-rotation) onto the floor and into frame 2's patch,
and fits the pseudo-similarity by least squares.  Run through the pipeline,
it checks frames, signs and scales of de-rotation, velocity and
dead-reckoning before any network is involved.

Convention: world z up, floor at ``z = floor_z`` (0 in the simulator), poses
from ``log.gt_*`` (``W_q_B`` and body origin) and ``log.B_T_C``; pixels and
labels as in :mod:`prgflow.odometry.flow_estimators`.
"""

from __future__ import annotations

import numpy as np

from prgflow.errors import InputError
from prgflow.flightlog import FlightLog
from prgflow.odometry.derotate import LABEL_PX
from prgflow.odometry.derotate import PatchPair
from prgflow.odometry.quaternion import quat_slerp, quat_to_matrix


def camera_poses_at(log: FlightLog, t: np.ndarray) -> np.ndarray:
    """True ``[N, 4, 4]`` ``W_T_C`` at times ``t`` (positions interpolated, attitude slerped)."""
    if log.gt_t is None or log.gt_pos is None or log.gt_quat is None:
        raise InputError(f"{log.name}: the oracle needs ground truth (gt_t, gt_pos, gt_quat); this log has none")
    pos = np.stack([np.interp(t, log.gt_t, log.gt_pos[:, k]) for k in range(3)], axis=1)
    W_T_B = np.tile(np.eye(4), (len(t), 1, 1))
    W_T_B[:, :3, :3] = quat_to_matrix(quat_slerp(t, log.gt_t, log.gt_quat))
    W_T_B[:, :3, 3] = pos
    return W_T_B @ log.B_T_C


def fit_pseudo_similarity(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Least-squares ``[s, tx, ty]`` with ``q2 = (1 + s) q1 + 150 t`` for ``[N, 2]`` centred patch px."""
    m1, m2 = q1.mean(0), q2.mean(0)
    a = np.sum((q1 - m1) * (q2 - m2)) / np.sum((q1 - m1) ** 2)
    t = (m2 - a * m1) / LABEL_PX
    return np.array([a - 1.0, t[0], t[1]])


class GroundTruthOracle:
    name = "oracle"
    estimates_zoom = True

    def __init__(self, log: FlightLog, floor_z: float = 0.0, grid: int = 9) -> None:
        if log is None:
            raise InputError("the oracle estimator needs the flight log (with ground truth)")
        self.log = log
        self.floor_z = floor_z
        self.K = np.asarray(log.K, float)
        self.grid = grid

    def _pair(self, pair: PatchPair, W_T_C0: np.ndarray, W_T_C1: np.ndarray) -> np.ndarray:
        side = pair.geometry.side
        g = np.linspace(0, side - 1, self.grid)
        px, py = np.meshgrid(g, g)
        p1 = np.stack([px.ravel(), py.ravel(), np.ones(px.size)])  # [3, G]
        rays = W_T_C0[:3, :3] @ np.linalg.inv(self.K) @ (pair.frame0_from_patch1 @ p1)
        lam = (self.floor_z - W_T_C0[2, 3]) / rays[2]
        X = W_T_C0[:3, 3:4] + lam * rays  # floor points [3, G]
        X_C1 = W_T_C1[:3, :3].T @ (X - W_T_C1[:3, 3:4])
        p2 = np.linalg.inv(pair.frame1_from_patch2) @ (self.K @ X_C1)
        c = (side - 1) / 2
        return fit_pseudo_similarity((p1[:2] / p1[2]).T - c, (p2[:2] / p2[2]).T - c)

    def estimate_pairs(self, pairs: list[PatchPair]) -> np.ndarray:
        idx = np.array([[p.i0, p.i1] for p in pairs])
        poses = camera_poses_at(self.log, self.log.cam_t[idx.ravel()]).reshape(len(pairs), 2, 4, 4)
        return np.stack([self._pair(p, T[0], T[1]) for p, T in zip(pairs, poses)])
