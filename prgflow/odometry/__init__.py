"""Odometry: Madgwick attitude, de-rotation, metric velocity, dead-reckoning, the pipeline."""

from prgflow.odometry.flow_estimators import DEFAULT_ESTIMATOR, FLOW_ESTIMATORS, PatchPair, available_estimators, build_flow_estimator
from prgflow.odometry.madgwick import MadgwickConfig, madgwick_batch, madgwick_imu_step, madgwick_marg_step
from prgflow.odometry.pipeline import OdometryResult, PipelineConfig, run_odometry

__all__ = [
    "DEFAULT_ESTIMATOR",
    "FLOW_ESTIMATORS",
    "MadgwickConfig",
    "OdometryResult",
    "PatchPair",
    "PipelineConfig",
    "available_estimators",
    "build_flow_estimator",
    "madgwick_batch",
    "madgwick_imu_step",
    "madgwick_marg_step",
    "run_odometry",
]
