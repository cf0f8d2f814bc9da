"""Corners tracked by pyramidal Lucas-Kanade, then a robust fit: FAST and Harris.

Neither FAST (Rosten & Drummond 2006) nor Harris (Harris & Stephens 1988) has
a descriptor, so the corners found in ``P1`` are *tracked* into ``P2`` with
pyramidal Lucas-Kanade (Bouguet 2000, ``cv2.calcOpticalFlowPyrLK``), kept only
if tracking back lands within ``fb_max_px`` of the start (forward-backward
check), and fitted by :func:`ransac_pseudo_similarity`.

A 128 px patch allows only three pyramid levels, too few for the 30-60 px
shifts of the benchmark, so the tracker starts every corner at a global
translation prior from phase correlation of the whole patches
(``cv2.phaseCorrelate``, well under a millisecond); LK then resolves the
zoom and the residual shift per corner.

Convention: corner positions are patch pixel coordinates, see
:mod:`prgflow.baselines.fit`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np

from prgflow.baselines.base import NAN3, Baseline, BaselineCard, phase_correlation_shift
from prgflow.baselines.fit import RansacConfig, ransac_pseudo_similarity


@dataclass(frozen=True)
class TrackConfig:
    max_corners: int = 150
    win_size: int = 21
    max_level: int = 3  # 1/8 resolution at the top: 60 px shifts become 7.5 px
    fb_max_px: float = 1.0
    translation_prior: bool = True  # start LK at the phase-correlation shift
    ransac: RansacConfig = RansacConfig()


Detector = Callable[[np.ndarray, int], np.ndarray]  # grey -> [N, 2] float32 corners


def fast_corners(grey: np.ndarray, max_corners: int) -> np.ndarray:
    """FAST-9 corners (threshold 10, non-max suppressed), strongest ``max_corners``."""
    kps = cv2.FastFeatureDetector_create(threshold=10, nonmaxSuppression=True).detect(grey, None)
    kps = sorted(kps, key=lambda k: -k.response)[:max_corners]
    return np.array([k.pt for k in kps], dtype=np.float32).reshape(-1, 2)


def harris_corners(grey: np.ndarray, max_corners: int) -> np.ndarray:
    """Harris corners (k = 0.04) via ``cv2.goodFeaturesToTrack(useHarrisDetector=True)``."""
    pts = cv2.goodFeaturesToTrack(
        grey, maxCorners=max_corners, qualityLevel=0.001, minDistance=3, blockSize=5, useHarrisDetector=True, k=0.04
    )
    return np.zeros((0, 2), np.float32) if pts is None else pts.reshape(-1, 2).astype(np.float32)


class TrackingBaseline(Baseline):
    def __init__(self, card: BaselineCard, detector: Detector, cfg: TrackConfig = TrackConfig()) -> None:
        self.card = card
        self.detector = detector
        self.cfg = cfg

    def estimate_grey(self, g1: np.ndarray, g2: np.ndarray) -> np.ndarray:
        cfg = self.cfg
        x1 = self.detector(g1, cfg.max_corners)
        if len(x1) < cfg.ransac.min_inliers:
            return NAN3
        lk = dict(
            winSize=(cfg.win_size, cfg.win_size),
            maxLevel=cfg.max_level,
            criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01),
        )
        p1 = x1.reshape(-1, 1, 2)
        guess = p1 + phase_correlation_shift(g1, g2)[0].astype(np.float32) if cfg.translation_prior else p1.copy()
        x2, st, _ = cv2.calcOpticalFlowPyrLK(g1, g2, p1, guess, flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **lk)
        back, st_b, _ = cv2.calcOpticalFlowPyrLK(g2, g1, x2, None, **lk)
        fb = np.linalg.norm(back.reshape(-1, 2) - x1, axis=1)
        keep = (st.ravel() == 1) & (st_b.ravel() == 1) & (fb < cfg.fb_max_px)
        return ransac_pseudo_similarity(x1[keep], x2.reshape(-1, 2)[keep], cfg.ransac)


def fast_lk() -> TrackingBaseline:
    return TrackingBaseline(
        BaselineCard(
            "fast",
            "FAST",
            "cv2.FastFeatureDetector (FAST-9) corners tracked by cv2.calcOpticalFlowPyrLK "
            "started at a phase-correlation shift (forward-backward check), RANSAC pseudo-similarity",
        ),
        fast_corners,
    )


def harris_lk() -> TrackingBaseline:
    return TrackingBaseline(
        BaselineCard(
            "harris",
            "Harris",
            "cv2.goodFeaturesToTrack(useHarrisDetector=True) corners tracked by cv2.calcOpticalFlowPyrLK "
            "started at a phase-correlation shift (forward-backward check), RANSAC pseudo-similarity",
        ),
        harris_corners,
    )
