"""Detect, describe, match, robust fit: the descriptor-based baselines.

SURF (Bay et al. 2006) is patented and absent from OpenCV's PyPI builds, so
SIFT (Lowe 2004), the scale-space blob detector + gradient histogram it was
designed to approximate, stands in.  BRISK (Leutenegger et al. 2011) moved to
opencv-contrib in OpenCV 5; its closest free relative in the main module is
ORB configured the BRISK way (plain FAST score, a sqrt(2) scale pyramid like
BRISK's octaves + intra-octaves, binary descriptor matched by Hamming
distance).  Every match set is fitted by :func:`ransac_pseudo_similarity`.

Convention: keypoints are patch pixel coordinates, see
:mod:`prgflow.baselines.fit`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np

from prgflow.baselines.base import NAN3, Baseline, BaselineCard
from prgflow.baselines.fit import RansacConfig, ransac_pseudo_similarity


@dataclass(frozen=True)
class MatchConfig:
    ratio: float = 0.8  # Lowe's ratio test on the two nearest neighbours
    ransac: RansacConfig = RansacConfig()


class DescriptorBaseline(Baseline):
    """Keypoints + descriptors in both patches, ratio-test matching, RANSAC fit."""

    def __init__(
        self,
        card: BaselineCard,
        make_feature: Callable[[], cv2.Feature2D],
        norm: int,
        cfg: MatchConfig = MatchConfig(),
    ) -> None:
        self.card = card
        self.feature = make_feature()
        self.matcher = cv2.BFMatcher(norm)
        self.cfg = cfg

    def estimate_grey(self, g1: np.ndarray, g2: np.ndarray) -> np.ndarray:
        k1, d1 = self.feature.detectAndCompute(g1, None)
        k2, d2 = self.feature.detectAndCompute(g2, None)
        if d1 is None or d2 is None or len(k1) < 2 or len(k2) < 2:
            return NAN3
        pairs = self.matcher.knnMatch(d1, d2, k=2)
        good = [m[0] for m in pairs if len(m) == 2 and m[0].distance < self.cfg.ratio * m[1].distance]
        if not good:
            return NAN3
        x1 = np.array([k1[m.queryIdx].pt for m in good])
        x2 = np.array([k2[m.trainIdx].pt for m in good])
        return ransac_pseudo_similarity(x1, x2, self.cfg.ransac)


def sift_for_surf() -> DescriptorBaseline:
    return DescriptorBaseline(
        BaselineCard(
            "surf",
            "SURF",
            "cv2.SIFT_create (DoG keypoints, 128-d descriptor), L2 ratio test, RANSAC pseudo-similarity",
            "SURF is patented and not in OpenCV's PyPI builds: SIFT stands in",
        ),
        lambda: cv2.SIFT_create(nfeatures=500),
        cv2.NORM_L2,
    )


def orb() -> DescriptorBaseline:
    return DescriptorBaseline(
        BaselineCard(
            "orb",
            "ORB",
            "cv2.ORB_create (FAST + Harris ranking, 1.2 pyramid, rBRIEF), Hamming ratio test, RANSAC",
        ),
        # patches are small: shrink the border margin and patch so keypoints survive
        lambda: cv2.ORB_create(nfeatures=500, scaleFactor=1.2, nlevels=4, edgeThreshold=15, patchSize=15),
        cv2.NORM_HAMMING,
    )


def orb_for_brisk() -> DescriptorBaseline:
    return DescriptorBaseline(
        BaselineCard(
            "brisk",
            "Brisk",
            "cv2.ORB_create with FAST score and a sqrt(2) pyramid (BRISK-like scale space), binary "
            "descriptor, Hamming ratio test, RANSAC",
            "BRISK moved to opencv-contrib in OpenCV 5: ORB set up with BRISK's scale space stands in",
        ),
        lambda: cv2.ORB_create(
            nfeatures=500,
            scaleFactor=float(np.sqrt(2.0)),
            nlevels=3,
            edgeThreshold=15,
            patchSize=15,
            scoreType=cv2.ORB_FAST_SCORE,
        ),
        cv2.NORM_HAMMING,
    )
