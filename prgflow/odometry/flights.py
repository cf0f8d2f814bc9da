"""Run the odometry on a flight and evaluate it: one row of the paper's Table "TrajEval".

Pure orchestration (no printing, no files): :mod:`prgflow.cli.fly` turns rows
into tables, plots and TUM files.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prgflow.errors import InputError
from prgflow.flightlog import FlightLog
from prgflow.odometry.flow_estimators import FlowEstimator
from prgflow.odometry.pipeline import OdometryResult, PipelineConfig, run_odometry
from prgflow.paper import paper_rows
from prgflow.trajectory.align import Alignment
from prgflow.trajectory.errors import TrajectoryErrors, ground_truth_at, trajectory_errors

# PRGFlow Table "TrajEval" (the paper's real flights; metres; prgflow.paper): x, y, z, rmse, length
PAPER_TRAJEVAL: dict[str, tuple[float, float, float, float, float]] = {
    name: tuple(row.values()) for name, row in paper_rows("TrajEval").items()  # type: ignore[misc]
}


@dataclass
class FlightRun:
    trajectory: str
    estimator: str
    camera_noise: bool
    result: OdometryResult
    errors: TrajectoryErrors
    alignment: Alignment
    gt_at_est: np.ndarray  # [N, 3] ground truth at the estimate times

    def row(self) -> dict:
        e = self.errors
        return {
            "trajectory": self.trajectory,
            "estimator": self.estimator,
            "camera_noise": self.camera_noise,
            "length_m": e.length_m,
            "rmse_m": e.rmse_m,
            "err_x_m": e.err_x_m,
            "err_y_m": e.err_y_m,
            "err_z_m": e.err_z_m,
            "rmse_pct_of_length": e.rmse_pct_of_length,
            "drift_pct": e.drift_pct,
            "alignment": e.alignment,
            "frames": self.result.frames,
            "frames_per_s": self.result.frames_per_s,
            "failed_pairs": int(self.result.failed.sum()),
            "pairs": len(self.result.failed),
            "sensor_issues": self.result.issues,  # what the sensor policy dropped, bridged or held (prgflow.logpolicy)
        }


def evaluate_flight(
    log: FlightLog,
    estimator: FlowEstimator,
    config: PipelineConfig = PipelineConfig(),
    alignment: str = "posyaw",
    trajectory: str | None = None,
    camera_noise: bool = False,
) -> FlightRun:
    """Run :func:`run_odometry` and align/evaluate against the log's ground truth."""
    if log.gt_t is None or log.gt_pos is None:
        raise InputError(f"{log.name}: no ground truth in this log, so there is nothing to evaluate against")
    res = run_odometry(log, estimator, config)
    gt = ground_truth_at(res.t, log.gt_t, log.gt_pos)
    ok = np.isfinite(gt).all(axis=1)
    errors, al = trajectory_errors(res.pos[ok], gt[ok], alignment)
    return FlightRun(trajectory or log.name, estimator.name, camera_noise, res, errors, al, gt)
