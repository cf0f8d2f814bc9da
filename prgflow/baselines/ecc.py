"""ECC image alignment (Evangelidis & Psarakis 2008, ``cv2.findTransformECC``).

A strong extra beside the paper's rows: direct (dense) alignment maximising
the enhanced correlation coefficient.  It fits a full affine warp
(``MOTION_AFFINE``) coarse to fine over a 3-level pyramid, started at the
phase-correlation shift, and projects the result onto the pseudo-similarity
(least-squares zoom ``trace(A) / 2``; the shift is where the patch centre
goes).  A level that does not converge keeps the previous level's warp; if the
finest level fails the pair has no estimate.

Convention:
    ``findTransformECC(template=P1, input=P2)`` returns ``W`` with
    ``P2(W x1) ~ P1(x1)``, i.e. ``W`` maps patch pixel ``x1`` of ``P1`` to where
    that content is in ``P2``: ``x2 = A x1 + b`` (the direction of the label).
    A pyramid level with factor ``f`` (``cv2.resize`` INTER_AREA, pixel centres)
    has coordinates ``x_f = (x + 0.5) / f - 0.5``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from prgflow.baselines.base import NAN3, Baseline, BaselineCard, phase_correlation_shift
from prgflow.baselines.fit import PATCH_CENTRE, pixel_model_to_label


@dataclass(frozen=True)
class ECCConfig:
    factors: tuple[int, ...] = (4, 2, 1)  # pyramid, coarse to fine
    iterations: int = 50
    eps: float = 1e-5
    gauss_filt_size: int = 3
    translation_prior: bool = True


def _level_matrix(f: float) -> np.ndarray:
    """3x3 ``S_f``: full-resolution pixel -> level-``f`` pixel (pixel-centre convention)."""
    return np.array([[1 / f, 0, 0.5 / f - 0.5], [0, 1 / f, 0.5 / f - 0.5], [0, 0, 1]])


def affine_to_label(w: np.ndarray) -> np.ndarray:
    """2x3 pixel affine ``x2 = A x1 + b`` -> label ``[s, tx, ty]`` (LS zoom, centre's shift)."""
    a, b = w[:, :2], w[:, 2]
    c = np.array([PATCH_CENTRE, PATCH_CENTRE])
    zoom = 0.5 * (a[0, 0] + a[1, 1])  # argmin_z ||A - z I||_F
    return pixel_model_to_label(zoom - 1.0, a @ c + b - c)


class ECCBaseline(Baseline):
    card = BaselineCard(
        "ecc",
        "",
        "cv2.findTransformECC (MOTION_AFFINE, pyramid 1/4-1/2-1, phase-correlation start), "
        "projected to the pseudo-similarity",
    )

    def __init__(self, cfg: ECCConfig = ECCConfig()) -> None:
        self.cfg = cfg

    def _initial(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        w = np.eye(3)
        if self.cfg.translation_prior:
            w[:2, 2] = phase_correlation_shift(a, b)[0]
        return w

    def estimate_grey(self, g1: np.ndarray, g2: np.ndarray) -> np.ndarray:
        cfg = self.cfg
        a, b = g1.astype(np.float32), g2.astype(np.float32)
        w_full = self._initial(a, b)
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, cfg.iterations, cfg.eps)
        for f in cfg.factors:
            size = (max(8, round(a.shape[1] / f)), max(8, round(a.shape[0] / f)))
            af = cv2.resize(a, size, interpolation=cv2.INTER_AREA) if f > 1 else a
            bf = cv2.resize(b, size, interpolation=cv2.INTER_AREA) if f > 1 else b
            s = _level_matrix(f)
            w_level = (s @ w_full @ np.linalg.inv(s))[:2].astype(np.float32)
            try:
                _cc, w_level = cv2.findTransformECC(af, bf, w_level, cv2.MOTION_AFFINE, criteria, None, cfg.gauss_filt_size)
            except cv2.error:
                if f == cfg.factors[-1]:
                    return NAN3
                continue
            w3 = np.vstack([w_level.astype(np.float64), [0, 0, 1]])
            w_full = np.linalg.inv(s) @ w3 @ s
        if not np.isfinite(w_full).all():
            return NAN3
        return affine_to_label(w_full[:2])
