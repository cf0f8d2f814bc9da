"""Odometry: Madgwick attitude, de-rotation, metric velocity, dead-reckoning, the pipeline.

The names below are re-exported lazily (PEP 562): ``import prgflow.odometry.madgwick``
loads numpy only, and torch / OpenCV are imported when a name that needs them
(the pipeline, the flow estimators) is first used.
"""

from __future__ import annotations

import importlib

# re-exported name -> the submodule that defines it
_EXPORTS: dict[str, str] = {
    "DEFAULT_ESTIMATOR": "flow_estimators",
    "FLOW_ESTIMATORS": "flow_estimators",
    "PatchPair": "derotate",
    "available_estimators": "flow_estimators",
    "build_flow_estimator": "flow_estimators",
    "MadgwickConfig": "madgwick",
    "madgwick_batch": "madgwick",
    "madgwick_imu_step": "madgwick",
    "madgwick_marg_step": "madgwick",
    "OdometryResult": "pipeline",
    "PipelineConfig": "pipeline",
    "run_odometry": "pipeline",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    """Import the submodule that defines ``name`` on first use."""
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
