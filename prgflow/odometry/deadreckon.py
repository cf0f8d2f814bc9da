"""Dead-reckoning: camera displacements -> body positions in the world. Pure NumPy.

Convention: ``d_C`` is a camera displacement in frame-1 camera coordinates
(:mod:`prgflow.odometry.velocity`), ``W_R_C1`` rotates it into the world
(attitude estimate), and the body origin sits at ``-W_R_B B_t_C`` from the
camera centre, so the body moves by ``W_R_C1 d_C - (W_R_B1 - W_R_B0) B_t_C``.
"""

from __future__ import annotations

import numpy as np


def body_displacements(
    d_C: np.ndarray, W_R_C1: np.ndarray, W_R_B0: np.ndarray, W_R_B1: np.ndarray, B_t_C: np.ndarray
) -> np.ndarray:
    """``[N, 3]`` world displacements of the body origin over each pair."""
    d_W = np.einsum("nij,nj->ni", W_R_C1, d_C)
    lever = np.einsum("nij,j->ni", W_R_B1 - W_R_B0, np.asarray(B_t_C, float))
    return d_W - lever


def integrate(displacements: np.ndarray, p0: np.ndarray) -> np.ndarray:
    """Positions ``[N + 1, 3]``: ``p_{k+1} = p_k + dp_k`` from ``p0``."""
    return np.concatenate([np.asarray(p0, float)[None], np.asarray(p0, float) + np.cumsum(displacements, axis=0)])


def hold_failures(displacements: np.ndarray, dt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Replace NaN displacements (no estimate) by the last valid velocity times ``dt``.

    Returns ``(displacements, failed mask)``; before the first valid estimate the
    velocity is zero (hover).
    """
    d = np.array(displacements, float)
    failed = ~np.isfinite(d).all(axis=1)
    v_last = np.zeros(3)
    for k in range(len(d)):
        if failed[k]:
            d[k] = v_last * dt[k]
        else:
            v_last = d[k] / dt[k]
    return d, failed
