"""The ground-truth oracle of the odometry (:mod:`prgflow.odometry.oracle`) in the registry.

It is not a patch-pair estimator: it needs the flight log (true poses) and
where each patch was cut, so it answers ``estimate_pairs(PatchPair list)``;
``estimate(p1, p2)`` on bare patches is an :class:`~prgflow.errors.InputError`.
"""

from __future__ import annotations

import numpy as np

from prgflow.errors import InputError
from prgflow.estimators.protocol import EstimatorCard

ORACLE_CARD = EstimatorCard(
    "oracle", "oracle",
    "the warp a perfect estimator returns: true poses of the flight log and the floor plane, least-squares fit",
    parts=("oracle",), blank="finite", needs=("log",),
)


class OracleEstimator:
    batched_inner = True

    def __init__(self, log) -> None:
        from prgflow.odometry.oracle import GroundTruthOracle

        self.inner = GroundTruthOracle(log)
        self.card = ORACLE_CARD
        self.name = "oracle"

    def estimate_pairs(self, pairs) -> np.ndarray:
        return self.inner.estimate_pairs(pairs)

    def estimate(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        raise InputError("the oracle estimates PatchPairs cut from its flight log (estimate_pairs), not bare patches")
