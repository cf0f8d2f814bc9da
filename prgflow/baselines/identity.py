"""The identity predictor (all zeros): the paper's reference row."""

from __future__ import annotations

import numpy as np

from prgflow.baselines.base import Baseline, BaselineCard


class IdentityBaseline(Baseline):
    """Predicts no motion, ``h = [0, 0, 0]``; its errors are the table's ``I_scale``, ``I_trans``."""

    card = BaselineCard("identity", "Identity", "constant zero prediction")

    def estimate_grey(self, g1: np.ndarray, g2: np.ndarray) -> np.ndarray:
        return np.zeros(3)
