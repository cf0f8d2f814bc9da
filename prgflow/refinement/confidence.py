"""Per-estimate confidence: photometric agreement of the aligned patches, calibrated.

The score is the ZNCC of ``P1`` and ``P2`` under the estimated warp
(:func:`prgflow.refinement.lucas_kanade.alignment_score`; any estimator's
output can be scored).  A correct alignment of two textured patches
correlates close to 1; a wrong one far lower.  The feature
``x = -log10(1 - ZNCC)`` spreads the values near 1; a logistic curve
``P(good | x) = 1 / (1 + exp(-(w x + b)))`` turns it into a probability that
the pair's error is below ``good_px`` (paper px, ``E_scale + E_trans``).

Calibration (:func:`fit_calibration`) uses labelled pairs that are *not* the
test sets (the procedural validation images); the reliability table and plot
(:func:`reliability`) are then computed on the frozen test sets.
Pure functions (NumPy, and the Lucas-Kanade of this package); the shipped coefficients live in ``confidence.json`` beside this
file and are written by ``prgflow bench confidence --write-calibration``.

Certifiability (:func:`certifiability`): a ZNCC close to 1 only certifies an
alignment along directions in which the patches carry structure.  Two identical
smooth patches (a ramp, a blur, the centre of a huge frame) correlate at 0.99
under a 10 % zoom error, so the ZNCC alone would call such an estimate good.
Nor does it certify an estimate that is not where the score peaks: on smooth
content the ZNCC stays high a few px away from the right alignment.  The
confidence is therefore ``P(good | ZNCC) * c(P1, P2, h)`` with ``c`` in [0, 1]
(:func:`certifiability`: a structure term from the patches' gradients and an
optimum term from a few Gauss-Newton steps of the score); ``c`` is exactly 1 on
textured patches at the score's optimum, so the fitted calibration and the
refined estimator's confidence are unchanged.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass

import numpy as np

from prgflow.errors import CheckpointError
from prgflow.refinement.lucas_kanade import LKConfig

OPTIMUM_LK = LKConfig(levels=1, iterations=(10,))  # the Gauss-Newton steps of optimum_distance (full resolution)

CALIBRATION_PATH = os.path.join(os.path.dirname(__file__), "confidence.json")
_EPS = 1e-6
FAIL_PAPER_PX = 10.0  # an estimate "fails" above this E_scale + E_trans (the benchmarks' threshold)
PX_PER_PAPER_PX = 150.0 / 64.0  # one paper px of E_trans is 150 / 64 true px of shift in a 128 px patch
CERT_FULL_RATIO = 1.0  # c = 1 while a failing misalignment would lower the confidence below 0.5 ...
CERT_ZERO_RATIO = 1.5  # ... and c = 0 once that needs a misalignment of 1.5 failure distances
HALF_DIAGONAL_PX = 90.5  # E_scale = 90.5 |ds| (half-diagonal of the 128 px patch, prgflow.metrics)
TRANS_UNIT_PAPER_PX = 64.0  # E_trans = 64 |dt|


@dataclass(frozen=True)
class Calibration:
    weight: float
    bias: float
    good_px: float  # a pair is "good" when E_scale + E_trans <= this (paper px)
    fitted_on: str  # what data the coefficients came from

    def as_dict(self) -> dict:
        return asdict(self)


def zncc_feature(zncc: np.ndarray) -> np.ndarray:
    """``-log10(1 - ZNCC)``, clipped to [0, 6]; NaN (no estimate) -> 0."""
    z = np.nan_to_num(np.asarray(zncc, dtype=np.float64), nan=-1.0)
    return np.clip(-np.log10(np.clip(1.0 - z, _EPS, 2.0)), 0.0, 6.0)


def confidence_from_zncc(zncc: np.ndarray, cal: Calibration, certifiability: np.ndarray | None = None) -> np.ndarray:
    """Calibrated ``P(error <= good_px)`` in [0, 1]; exactly 0 where there is no estimate (NaN).

    ``certifiability`` (same shape, from :func:`certifiability`) multiplies the
    probability; ``None`` = the ZNCC alone (patches known to be textured).
    """
    zncc = np.asarray(zncc, dtype=np.float64)
    p = 1.0 / (1.0 + np.exp(-(cal.weight * zncc_feature(zncc) + cal.bias)))
    if certifiability is not None:
        p = p * np.clip(np.asarray(certifiability, dtype=np.float64), 0.0, 1.0)
    return np.where(np.isfinite(zncc), p, 0.0)


def _binomial_smooth(g: np.ndarray) -> np.ndarray:
    """Separable [1 4 6 4 1] / 16 filter (about a Gaussian of sigma 1 px, the alignment score's blur); edges replicated."""
    k = np.array([1.0, 4.0, 6.0, 4.0, 1.0]) / 16.0
    rows, cols = g.shape
    p = np.pad(g, ((2, 2), (0, 0)), mode="edge")
    g = sum(k[i] * p[i : i + rows] for i in range(5))
    p = np.pad(g, ((0, 0), (2, 2)), mode="edge")
    return sum(k[i] * p[:, i : i + cols] for i in range(5))


def weakest_structure_px(patch: np.ndarray) -> float:
    """Structure length ``L`` (px) of one grey patch ``[H, W]`` along its least-constrained warp direction.

    Convention: pixel ``x`` right, ``y`` down, centred on the patch centre
    (``u = x - (W - 1) / 2``); the warp is ``u2 = (1 + s) u1 + b`` as
    :mod:`prgflow.refinement.lucas_kanade`, with the zoom measured as the
    shift ``s * R`` it causes at the patch's RMS radius ``R`` (px), so that
    the three parameters ``(s R, b_x, b_y)`` are all in px.

    The patch (smoothed as the alignment score smooths it) is standardised to
    zero mean and unit variance, ``g``.  Its steepest-descent images
    ``J = [(g_x u_x + g_y u_y) / R, g_x, g_y]`` (Baker & Matthews) are made
    orthogonal to ``1`` and ``g`` (the ZNCC ignores gain and bias, so a ramp
    under a zoom or a shift is the same ramp), and ``M = mean(J J^T)`` is the
    3 x 3 Gauss-Newton Hessian of ``(1 - ZNCC)`` in these units:
    ``1 - ZNCC ~ d^T M d / 2`` for a small misalignment ``d`` (px).  With
    ``lambda_min`` its smallest eigenvalue (no texture along some axis, or none
    that a zoom changes, makes it small), ``L = 1 / sqrt(lambda_min)`` is the
    misalignment along the weakest direction that lowers the ZNCC by about 0.5.
    ``inf`` for a flat patch.
    """
    g = np.asarray(patch, dtype=np.float64)
    if g.ndim == 3:
        g = g[..., 0]
    g = _binomial_smooth(g)
    sd = float(g.std())
    if not np.isfinite(sd) or sd < 1e-9:
        return float("inf")
    g = (g - g.mean()) / sd
    gy, gx = np.gradient(g)
    rows, cols = g.shape
    ys, xs = np.mgrid[0:rows, 0:cols].astype(np.float64)
    ux, uy = xs - (cols - 1) / 2.0, ys - (rows - 1) / 2.0
    radius = float(np.sqrt(np.mean(ux * ux + uy * uy)))
    J = np.stack([(gx * ux + gy * uy) / radius, gx, gy]).reshape(3, -1)
    basis = np.stack([np.ones(g.size), g.ravel()]) / np.sqrt(g.size)  # orthonormal: g has zero mean, unit variance
    J = J - (J @ basis.T) @ basis
    lam = float(np.linalg.eigvalsh(J @ J.T / g.size)[0])
    return float("inf") if lam <= 1e-12 else 1.0 / np.sqrt(lam)


def structure_term(p1: np.ndarray, p2: np.ndarray, cal: Calibration) -> float:
    """In [0, 1]: whether the patches carry the texture a ZNCC needs to reject a failing alignment.

    With ``L`` the larger :func:`weakest_structure_px` of the two patches and
    ``D = 1 - ZNCC`` at which the calibration gives confidence 0.5
    (``D = 10^(bias / weight)``, about 0.2), a misalignment of
    ``d_half = L sqrt(2 D)`` px along the weakest direction still keeps the
    confidence at 0.5.  Compared with the failure distance
    ``d_fail = FAIL_PAPER_PX * 150 / 64`` px (10 paper px of shift, 23 px):
    ``r = d_half / d_fail`` and ``term = clip((1.5 - r) / (1.5 - 1), 0, 1)``.
    So the term is 1 while a failing misalignment would already be rejected
    (``L`` up to about 37 px: all but a handful of the frozen sets' pairs), below
    0.5 once even 1.25 failure distances would be accepted (``L`` above about
    47 px: a ramp, a heavy blur, the centre of a hugely upscaled frame), and 0
    for flat patches.
    """
    length = max(weakest_structure_px(p1), weakest_structure_px(p2))
    if not np.isfinite(length):
        return 0.0
    half_drop = 10.0 ** (cal.bias / cal.weight) if cal.weight > 0 else 1.0
    ratio = length * np.sqrt(2.0 * min(half_drop, 1.0)) / (FAIL_PAPER_PX * PX_PER_PAPER_PX)
    return float(np.clip((CERT_ZERO_RATIO - ratio) / (CERT_ZERO_RATIO - CERT_FULL_RATIO), 0.0, 1.0))


def optimum_distance(p1: np.ndarray, p2: np.ndarray, h: np.ndarray) -> float:
    """Paper px from the estimate ``h`` to where the alignment score itself would put it; 0 if nowhere better.

    A few Gauss-Newton (inverse-compositional Lucas-Kanade) steps of the very
    score the confidence reads, started at ``h`` on the full-resolution patches
    (:data:`OPTIMUM_LK`), give ``h*``; the distance is
    ``90.5 |s* - s| + 64 |t* - t|`` (the form of ``E_scale + E_trans``), counted
    only when ``h*`` raises the ZNCC (a diverged or worse step says nothing).
    Smooth content gives a high ZNCC *near* the right alignment, and that is
    exactly where the linearisation holds: a network estimate 6 % off in zoom
    on a blurred patch is moved back by about 5 paper px, an estimate at the
    optimum (a refined one) by about 0.
    """
    from prgflow.refinement.lucas_kanade import alignment_score, refine

    h = np.asarray(h, dtype=np.float64)
    if not np.isfinite(h).all():
        return 0.0
    g1, g2 = np.asarray(p1), np.asarray(p2)
    z0, _ = alignment_score(g1, g2, h)
    r = refine(g1, g2, h, OPTIMUM_LK)
    if not (r.ok and np.isfinite(z0) and r.zncc > z0):
        return 0.0
    d = r.h - h
    return float(HALF_DIAGONAL_PX * abs(d[0]) + TRANS_UNIT_PAPER_PX * np.hypot(d[1], d[2]))


def optimum_term(distance_px: float, good_px: float) -> float:
    """1 while the score's optimum is within ``good_px`` of the estimate, 0 from ``2 good_px`` on, linear between."""
    return float(np.clip((2.0 * good_px - distance_px) / good_px, 0.0, 1.0))


def certifiability(p1: np.ndarray, p2: np.ndarray, h: np.ndarray, cal: Calibration) -> float:
    """How far the ZNCC of grey patches ``p1``, ``p2`` can certify the estimate ``h``, in [0, 1] (1 = fully).

    ``c = structure_term(p1, p2) * optimum_term(optimum_distance(p1, p2, h), good_px)``:
    the patches must carry texture in every direction of the warp (translation
    along both axes and zoom), and the estimate must sit where the score
    itself peaks.  A high ZNCC certifies an alignment only under both: a ZNCC
    of 0.99 on two copies of a ramp, or at a 6 % zoom error on a blurred patch,
    is no evidence.  On textured patches and at the score's optimum ``c = 1``
    (the refined estimator's confidence is unchanged); the confidence is
    :func:`confidence_from_zncc` times ``c``.
    Convention: ``h = [s, tx, ty]`` from ``p1`` to ``p2`` as :mod:`prgflow.refinement.lucas_kanade`.
    """
    term = structure_term(p1, p2, cal)
    if term == 0.0:
        return 0.0
    return term * optimum_term(optimum_distance(p1, p2, h), cal.good_px)


def certifiability_batch(g1: np.ndarray, g2: np.ndarray, h: np.ndarray, cal: Calibration) -> np.ndarray:
    """:func:`certifiability` of each pair of grey patch batches ``[N, H, W]`` and estimates ``[N, 3]`` -> ``[N]``."""
    h = np.asarray(h, dtype=np.float64).reshape(len(g1), 3)
    return np.array([certifiability(a, b, hk, cal) for a, b, hk in zip(g1, g2, h)], dtype=np.float64)


def fit_calibration(zncc: np.ndarray, error_px: np.ndarray, good_px: float, fitted_on: str, iterations: int = 50) -> Calibration:
    """Logistic regression of ``error <= good_px`` on :func:`zncc_feature` (Newton / IRLS, tiny ridge)."""
    x = zncc_feature(zncc)
    y = (np.nan_to_num(np.asarray(error_px, dtype=np.float64), nan=np.inf) <= good_px).astype(np.float64)
    X = np.stack([x, np.ones_like(x)], axis=1)
    beta = np.zeros(2)
    for _ in range(iterations):
        p = 1.0 / (1.0 + np.exp(-(X @ beta)))
        w = p * (1 - p) + 1e-9
        grad = X.T @ (y - p) - 1e-6 * beta
        hess = (X * w[:, None]).T @ X + 1e-6 * np.eye(2)
        step = np.linalg.solve(hess, grad)
        beta = beta + step
        if np.abs(step).max() < 1e-10:
            break
    return Calibration(float(beta[0]), float(beta[1]), float(good_px), fitted_on)


def reliability(confidence: np.ndarray, error_px: np.ndarray, good_px: float, bins: int = 10) -> list[dict]:
    """Rows per confidence bin: count, mean confidence, observed good rate, median and p90 error."""
    conf = np.asarray(confidence, dtype=np.float64)
    err = np.nan_to_num(np.asarray(error_px, dtype=np.float64), nan=np.inf)
    edges = np.linspace(0.0, 1.0, bins + 1)
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (conf >= lo) & ((conf < hi) if hi < 1.0 else (conf <= hi))
        if not sel.any():
            continue
        e = err[sel]
        rows.append({
            "bin": f"{lo:.1f}-{hi:.1f}", "n": int(sel.sum()), "mean_confidence": float(conf[sel].mean()),
            "good_rate": float(np.mean(e <= good_px)), "median_error_px": float(np.median(e)),
            "p90_error_px": float(np.quantile(e, 0.9)),
        })
    return rows


def expected_calibration_error(rows: list[dict]) -> float:
    """Count-weighted mean |mean confidence - observed good rate| over the bins."""
    n = sum(r["n"] for r in rows)
    return float(sum(r["n"] * abs(r["mean_confidence"] - r["good_rate"]) for r in rows) / max(n, 1))


def load_calibration(path: str = CALIBRATION_PATH) -> Calibration:
    try:
        with open(path, encoding="utf-8") as f:
            d = json.load(f)
        return Calibration(float(d["weight"]), float(d["bias"]), float(d["good_px"]), str(d.get("fitted_on", "")))
    except (OSError, KeyError, ValueError, TypeError) as err:
        raise CheckpointError(
            f"cannot read the confidence calibration {path}: {err}; re-create it with "
            "`prgflow bench confidence --write-calibration PATH`"
        ) from None
