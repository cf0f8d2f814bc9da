"""Trajectory evaluation: alignment (posyaw/se3/sim3/none), errors, TUM/EuRoC I/O."""

from prgflow.trajectory.align import ALIGNERS, Alignment, align, umeyama
from prgflow.trajectory.errors import TrajectoryErrors, ground_truth_at, relative_drift, trajectory_errors, trajectory_length
from prgflow.trajectory.tum import Trajectory, read_euroc_groundtruth, read_tum, write_tum

__all__ = [
    "ALIGNERS",
    "Alignment",
    "Trajectory",
    "TrajectoryErrors",
    "align",
    "ground_truth_at",
    "read_euroc_groundtruth",
    "read_tum",
    "relative_drift",
    "trajectory_errors",
    "trajectory_length",
    "umeyama",
    "write_tum",
]
