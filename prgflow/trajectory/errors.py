"""Trajectory errors after alignment: per axis, RMSE, length, drift per metre. Pure NumPy.

Convention: matched ``[N, 3]`` positions in metres, same timestamps, world
frame of the ground truth; "per axis" is the mean absolute error of each axis
(the paper's Table "TrajEval": "errors in individual axes (l1 distance)").
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from prgflow.errors import InputError
from prgflow.trajectory.align import Alignment, align


@dataclass(frozen=True)
class TrajectoryErrors:
    n: int
    length_m: float
    rmse_m: float
    err_x_m: float
    err_y_m: float
    err_z_m: float
    max_m: float
    rmse_pct_of_length: float
    drift_pct: float  # relative error per metre travelled (median over sub-trajectories), %
    alignment: str
    scale: float

    def as_dict(self) -> dict:
        return asdict(self)


def trajectory_length(positions: np.ndarray) -> float:
    """Sum of the segment lengths of a ``[N, 3]`` polyline."""
    p = np.asarray(positions, float)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0


def relative_drift(
    est_aligned: np.ndarray, gt: np.ndarray, fractions: tuple[float, ...] = (0.1, 0.2, 0.3, 0.4, 0.5)
) -> float:
    """Relative translation error per metre travelled, as a percentage.

    Sub-trajectories start at every pose and end where the ground truth has
    travelled ``d = fraction * length`` (the sub-trajectory lengths of Zhang &
    Scaramuzza 2018, Sec. V, scaled to the flight); the error of one is
    ``|(e_j - e_i) - (g_j - g_i)| / d`` after the global alignment.  Returns the
    median over all sub-trajectories of all lengths (NaN if the flight is too short).
    """
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(gt, axis=0), axis=1))])
    total = cum[-1]
    ratios = []
    for frac in fractions:
        d = frac * total
        if d <= 0:
            continue
        ends = np.searchsorted(cum, cum + d)
        ok = ends < len(cum)
        i, j = np.nonzero(ok)[0], ends[ok]
        if i.size == 0:
            continue
        err = np.linalg.norm((est_aligned[j] - est_aligned[i]) - (gt[j] - gt[i]), axis=1)
        ratios.append(err / (cum[j] - cum[i]))
    return float(np.median(np.concatenate(ratios)) * 100) if ratios else float("nan")


# below this ground-truth path length (a hover, a one-second cut of a flight that starts hovering) the RMSE as a
# share of the path says nothing: NaN, not the 1e14 % that a rounding-level length would give
MIN_LENGTH_FOR_PERCENT_M = 0.01


def trajectory_errors(est: np.ndarray, gt: np.ndarray, alignment: str = "posyaw") -> tuple[TrajectoryErrors, Alignment]:
    """Align ``est`` to ``gt`` and summarise the residuals (the paper's Table "TrajEval" columns and more)."""
    al = align(est, gt, alignment)
    e = al.apply(est)
    gt = np.asarray(gt, float)
    r = e - gt
    if len(r) == 0:
        raise InputError("no matched poses to evaluate")
    length = trajectory_length(gt)
    rmse = float(np.sqrt(np.mean(np.sum(r**2, axis=1))))
    mae = np.abs(r).mean(axis=0)
    return (
        TrajectoryErrors(
            n=len(r),
            length_m=length,
            rmse_m=rmse,
            err_x_m=float(mae[0]),
            err_y_m=float(mae[1]),
            err_z_m=float(mae[2]),
            max_m=float(np.linalg.norm(r, axis=1).max()),
            rmse_pct_of_length=100 * rmse / length if length >= MIN_LENGTH_FOR_PERCENT_M else float("nan"),
            drift_pct=relative_drift(e, gt),
            alignment=alignment,
            scale=al.scale,
        ),
        al,
    )


def ground_truth_at(t_query: np.ndarray, t_gt: np.ndarray, p_gt: np.ndarray, max_gap_s: float = 0.05) -> np.ndarray:
    """Ground-truth positions linearly interpolated at ``t_query``; NaN outside the
    ground truth's span or where its neighbouring samples are more than ``max_gap_s`` apart."""
    t_query = np.asarray(t_query, float)
    t_gt = np.asarray(t_gt, float)
    p_gt = np.asarray(p_gt, float)
    if len(t_gt) < 2:
        raise InputError(f"ground truth needs at least two samples, got {len(t_gt)}")
    out = np.stack([np.interp(t_query, t_gt, p_gt[:, k]) for k in range(3)], axis=1)
    j = np.clip(np.searchsorted(t_gt, t_query), 1, len(t_gt) - 1)
    bad = (t_query < t_gt[0]) | (t_query > t_gt[-1]) | ((t_gt[j] - t_gt[j - 1]) > max_gap_s)
    out[bad] = np.nan
    return out
