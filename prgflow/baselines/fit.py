"""Robust fit of the pseudo-similarity to point matches (pure NumPy).

Convention:
    Points are patch *pixel* coordinates ``(x, y)`` of the 128 x 128 patches
    (centre of the top-left pixel at ``(0, 0)``, x right, y down; see
    :mod:`prgflow.geometry.coords`).  A match ``(x1, x2)`` says that the scene
    point seen at ``x1`` in ``P1`` is seen at ``x2`` in ``P2``.  The model is a
    zoom about the patch centre ``c = (63.5, 63.5)`` plus a shift::

        x2 - c = (1 + s) (x1 - c) + t_px

    and the label of :mod:`prgflow.data.pairs` is ``h = [s, t_px / 150]``
    (one crop-normalised unit is 150 px; the patch and crop share their
    centre, so the zoom is the same about either).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prgflow.errors import InputError

PATCH_SIZE = 128
PATCH_CENTRE = (PATCH_SIZE - 1) / 2.0  # 63.5, pixel-centre convention
LABEL_UNIT_PX = 150.0  # pixels per crop-normalised unit (300 px crop / 2)


@dataclass(frozen=True)
class RansacConfig:
    threshold_px: float = 1.5  # inlier if |x2 - model(x1)| below this
    iterations: int = 200
    min_inliers: int = 4  # fewer than this -> no estimate (NaN)
    seed: int = 0


def pixel_model_to_label(zoom_minus_one: float, t_px: np.ndarray) -> np.ndarray:
    """``(s, t_px)`` about the patch centre -> label ``[s, tx, ty]`` (crop-normalised)."""
    return np.array([zoom_minus_one, t_px[0] / LABEL_UNIT_PX, t_px[1] / LABEL_UNIT_PX], dtype=np.float64)


def least_squares_fit(x1: np.ndarray, x2: np.ndarray) -> tuple[float, np.ndarray]:
    """Closed-form LS of ``x2 - c = z (x1 - c) + t`` (``z = 1 + s``): returns ``(s, t_px)``.

    With centred coordinates ``a = x1 - mean(x1)``, ``b = x2 - mean(x2)``:
    ``z = sum(a . b) / sum(a . a)`` and ``t = mean(x2) - c - z (mean(x1) - c)``.
    """
    m1, m2 = x1.mean(axis=0), x2.mean(axis=0)
    a, b = x1 - m1, x2 - m2
    den = float((a * a).sum())
    if den < 1e-9:  # all points coincide: zoom unobservable
        raise InputError("matches coincide; cannot fit a zoom")
    z = float((a * b).sum()) / den
    t = (m2 - PATCH_CENTRE) - z * (m1 - PATCH_CENTRE)
    return z - 1.0, t


def _residuals(x1: np.ndarray, x2: np.ndarray, s: float, t: np.ndarray) -> np.ndarray:
    pred = (1.0 + s) * (x1 - PATCH_CENTRE) + PATCH_CENTRE + t
    return np.linalg.norm(pred - x2, axis=1)


def ransac_pseudo_similarity(x1: np.ndarray, x2: np.ndarray, cfg: RansacConfig = RansacConfig()) -> np.ndarray:
    """Label ``[s, tx, ty]`` from matches ``[N, 2]`` by RANSAC + LS on inliers; NaN if too few.

    Minimal sample: two matches fix zoom and shift (3 unknowns, 4 equations).
    The best consensus set is refitted by least squares twice (inliers are
    re-selected after the first refit).
    """
    x1 = np.asarray(x1, dtype=np.float64).reshape(-1, 2)
    x2 = np.asarray(x2, dtype=np.float64).reshape(-1, 2)
    if x1.shape != x2.shape:
        raise InputError(f"need as many points in P2 as in P1, got {x1.shape} and {x2.shape}")
    n = len(x1)
    if n < max(2, cfg.min_inliers):
        return np.full(3, np.nan)
    rng = np.random.default_rng(cfg.seed)
    # all samples at once: [iterations, 2] index pairs with distinct members
    i = rng.integers(0, n, size=cfg.iterations)
    j = (i + rng.integers(1, n, size=cfg.iterations)) % n
    a1, b1 = x1[i] - PATCH_CENTRE, x1[j] - PATCH_CENTRE
    a2, b2 = x2[i] - PATCH_CENTRE, x2[j] - PATCH_CENTRE
    d1, d2 = b1 - a1, b2 - a2
    den = (d1 * d1).sum(axis=1)
    ok = den > 1.0  # sample points at least 1 px apart
    z = np.where(ok, (d1 * d2).sum(axis=1) / np.where(ok, den, 1.0), 1.0)
    t = a2 - z[:, None] * a1  # [iterations, 2]
    pred = z[:, None, None] * (x1[None] - PATCH_CENTRE) + PATCH_CENTRE + t[:, None, :]
    err = np.linalg.norm(pred - x2[None], axis=2)  # [iterations, n]
    score = np.where(ok, (err < cfg.threshold_px).sum(axis=1), -1)
    best = int(np.argmax(score))
    inliers = err[best] < cfg.threshold_px
    if score[best] < cfg.min_inliers:
        return np.full(3, np.nan)
    for _ in range(2):
        s, tt = least_squares_fit(x1[inliers], x2[inliers])
        new = _residuals(x1, x2, s, tt) < cfg.threshold_px
        if new.sum() < cfg.min_inliers:
            break
        inliers = new
    s, tt = least_squares_fit(x1[inliers], x2[inliers])
    return pixel_model_to_label(s, tt)
