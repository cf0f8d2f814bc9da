"""Benchmark metrics (pure NumPy), docs/protocol.md, "Metrics".

Units: "paper px" are the paper's pixels: ``E_scale = |ds| * 90.5`` (half
diagonal of the 128 x 128 patch, sqrt(64^2 + 64^2)) and ``E_trans = 64 * |dt|``.
Because the warp is normalised to the 300 px crop, one unit of ``t`` is really
150 px of image motion: "true px" = paper px * 150 / 64 for translation.
A prediction of NaN (an estimator that failed) counts as a failure and its
error as +inf, so failures can never hide as zeros.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from prgflow.errors import InputError

SCALE_PX = float(np.hypot(64.0, 64.0))  # 90.51
TRANS_PX = 64.0
TRUE_TRANS_PX = 150.0  # one crop-normalised unit, in pixels of the 300 px crop
FAILURE_THRESHOLD_PX = 10.0  # paper px, on E_scale + E_trans of a pair
COMPONENT_THRESHOLD_PX = 2.0  # paper px: a pair fails when E_scale or E_trans exceeds this (the robustness issue's rule)


def pair_errors(pred: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-pair ``(e_scale, e_trans)`` in paper px; NaN rows become +inf."""
    pred = np.asarray(pred, dtype=np.float64)
    truth = np.asarray(truth, dtype=np.float64)
    if pred.shape != truth.shape or pred.ndim != 2 or pred.shape[1] < 3:
        raise InputError(f"predictions {pred.shape} and labels {truth.shape} must both be [N, 3] (s, tx, ty)")
    e_s = np.abs(pred[:, 0] - truth[:, 0]) * SCALE_PX
    e_t = TRANS_PX * np.hypot(pred[:, 1] - truth[:, 1], pred[:, 2] - truth[:, 2])
    bad = ~np.isfinite(pred[:, :3]).all(axis=1)
    e_s[bad] = np.inf
    e_t[bad] = np.inf
    return e_s, e_t


@dataclass(frozen=True)
class ErrorSummary:
    n: int
    e_scale: float  # median, paper px
    e_trans: float  # median, paper px
    e_trans_true_px: float  # median, px of the 300 px crop
    e_scale_mean: float
    e_trans_mean: float
    e_scale_p90: float
    e_trans_p90: float
    failure_rate: float  # share of pairs with e_scale + e_trans > threshold, or no estimate
    failure_threshold_px: float
    no_estimate_rate: float

    def as_dict(self) -> dict:
        return asdict(self)


def _finite_mean(x: np.ndarray) -> float:
    f = x[np.isfinite(x)]
    return float(f.mean()) if f.size else float("nan")


def _percentile(x: np.ndarray, q: float) -> float:
    # np.percentile interpolates inf - inf = NaN next to a failure; the percentile is then +inf
    with np.errstate(invalid="ignore"):
        p = float(np.percentile(x, q))
    return float("inf") if np.isnan(p) and np.isinf(x).any() else p


def summarize(pred: np.ndarray, truth: np.ndarray, threshold_px: float = FAILURE_THRESHOLD_PX) -> ErrorSummary:
    """Medians (the paper's numbers), means (over pairs with an estimate), p90, failure rate."""
    e_s, e_t = pair_errors(pred, truth)
    n = len(e_s)
    no_est = ~np.isfinite(e_s)
    return ErrorSummary(
        n=n,
        e_scale=float(np.median(e_s)),
        e_trans=float(np.median(e_t)),
        e_trans_true_px=float(np.median(e_t) * TRUE_TRANS_PX / TRANS_PX),
        e_scale_mean=_finite_mean(e_s),
        e_trans_mean=_finite_mean(e_t),
        e_scale_p90=_percentile(e_s, 90),
        e_trans_p90=_percentile(e_t, 90),
        failure_rate=float(np.mean((e_s + e_t) > threshold_px)),
        failure_threshold_px=threshold_px,
        no_estimate_rate=float(no_est.mean()),
    )


def accuracy(e_scale: float, e_trans: float, i_scale: float, i_trans: float) -> float:
    """Paper Eq. (Acc) with its typo fixed: ``(1 - (E_s + E_t) / (I_s + I_t)) * 100``."""
    return (1.0 - (e_scale + e_trans) / (i_scale + i_trans)) * 100.0


def to_pixels(h: np.ndarray, patch_scale: float = 1.0) -> np.ndarray:
    """``[..., 3]`` -> ``[..., 3]``: zoom factor minus one, and the content shift in pixels.

    ``patch_scale`` = input pixels per patch pixel (1 for a centre crop,
    ``L / 128`` when an ``L`` px square was resized to the patch).
    """
    h = np.asarray(h, dtype=np.float64)
    return np.concatenate([h[..., :1], h[..., 1:3] * TRUE_TRANS_PX * patch_scale], axis=-1)
