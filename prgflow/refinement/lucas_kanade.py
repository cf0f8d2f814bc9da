"""Inverse-compositional Lucas-Kanade on the pseudo-similarity (pure NumPy/OpenCV math).

Baker & Matthews, "Lucas-Kanade 20 Years On: A Unifying Framework" (IJCV
2004), Sec. 3.2 (inverse compositional algorithm): the Hessian is built once
per pyramid level from the template's gradient; each iteration only warps the
input image.  Two additions from the same paper series:

* **Robust weights** (Baker et al., "Lucas-Kanade 20 Years On, Part 2",
  iteratively re-weighted least squares): Huber weights on the residual, with
  its scale from the median absolute deviation (``1.4826 * MAD``), re-computed
  every iteration (the weighted Hessian is only 3 x 3, so this costs nothing).
* **Photometric invariance** by "projecting out" a gain and bias
  (Hager & Belhumeur 1998; Baker & Matthews Part 3): both images are made
  zero-mean and unit-variance over the pixels that overlap, and the
  steepest-descent images are made zero-mean over the same pixels.

Coordinates and the model (as :mod:`prgflow.baselines.fit`):
    patch pixel ``x`` (top-left pixel centre at 0, x right, y down), centred
    ``u = x - c`` with ``c = 63.5`` for a 128 px patch.  The warp maps ``P1``
    (the template) to ``P2`` (the input): ``u2 = a u1 + b``, ``a = 1 + s``,
    ``b = 150 [tx, ty]`` px (label ``h = [s, tx, ty]`` of
    :mod:`prgflow.data.pairs`).  Pyramid level ``l`` comes from ``cv2.pyrDown``
    (fine pixel ``x = 2^l x_l``), so ``u_l = u / 2^l``, ``b_l = b / 2^l`` and
    ``a`` is the same at every level.

Inverse-compositional update for this group (``W(u; a, b) = a u + b``):
``W(p) <- W(p) o W(dp)^-1`` gives ``a <- a / da`` and ``b <- b - a db / da``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from prgflow.baselines.fit import LABEL_UNIT_PX

HUBER_K = 1.345  # Huber's constant for 95 % efficiency under Gaussian noise


@dataclass(frozen=True)
class LKConfig:
    levels: int = 3  # pyramid levels: 128, 64, 32 px for a 128 px patch
    iterations: tuple[int, ...] = (30, 20, 10)  # max iterations, coarsest level first
    tolerance_px: float = 0.005  # stop a level when an update moves the patch corners less than this (level px)
    blur_sigma: float = 1.0  # Gaussian pre-smoothing of both patches (px of the finest level)
    robust: bool = True  # Huber IRLS weights; False = plain least squares
    min_overlap: float = 0.25  # fewer overlapping pixels than this share -> diverged
    max_zoom_ratio: float = 2.0  # a outside [1 / r, r] -> diverged


@dataclass(frozen=True)
class LKResult:
    h: np.ndarray  # [3] label [s, tx, ty] after refinement (NaN if diverged)
    zncc: float  # zero-mean normalised cross-correlation of the aligned patches, finest level, [-1, 1]
    overlap: float  # share of P1's pixels that land inside P2
    iterations: int  # total over levels
    converged: bool  # the finest level met the tolerance
    ok: bool  # finite, inside the zoom range, enough overlap


def label_to_pixel(h: np.ndarray) -> tuple[float, np.ndarray]:
    """Label ``[s, tx, ty]`` -> ``(a, b)`` of ``u2 = a u1 + b`` (b in patch px)."""
    h = np.asarray(h, dtype=np.float64)
    return 1.0 + float(h[0]), h[1:3] * LABEL_UNIT_PX


def pixel_to_label(a: float, b: np.ndarray) -> np.ndarray:
    return np.array([a - 1.0, b[0] / LABEL_UNIT_PX, b[1] / LABEL_UNIT_PX], dtype=np.float64)


def _pyramid(img: np.ndarray, levels: int) -> list[np.ndarray]:
    out = [img]
    for _ in range(levels - 1):
        out.append(cv2.pyrDown(out[-1]))
    return out


def _centred_axis(n: int, centre: float) -> np.ndarray:
    return np.arange(n, dtype=np.float32) - np.float32(centre)


class _Level:
    """Pre-computed template data of one pyramid level (the IC algorithm's step 3-6).

    The warp is axis-aligned (``x2 = a x1 + b`` per axis), so the template pixels
    that land inside the input form a rectangle: rows ``y0..y1`` x columns
    ``x0..x1``.  Every per-iteration quantity is a slice of that rectangle (no
    gathers), and what depends on the template alone (its normalisation, the
    bias-projected steepest-descent images) is cached per rectangle, which
    rarely changes between iterations.
    """

    def __init__(self, template: np.ndarray, image: np.ndarray, factor: float, centre: float) -> None:
        self.T = template
        self.I = image
        self.f = factor
        hgt, wid = template.shape
        self.c = centre / factor
        self.ux, self.uy = _centred_axis(wid, self.c), _centred_axis(hgt, self.c)  # 1-D: column / row coordinates
        tx = cv2.Sobel(template, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8)
        ty = cv2.Sobel(template, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8)
        # steepest-descent images of W at the identity: dW/ds = u, dW/db = I  ([3, H, W])
        self.sd = np.stack([tx * self.ux[None, :] + ty * self.uy[:, None], tx, ty])
        self.half = 0.5 * max(hgt, wid)
        self.size = (wid, hgt)
        self._template_cache: dict[tuple[int, int, int, int], tuple | None] = {}

    def coverage(self, a: float, b_level: np.ndarray) -> tuple[tuple[int, int, int, int] | None, np.ndarray, np.ndarray]:
        """``(rows y0:y1, columns x0:x1)`` of template pixels whose warped position lies inside the input (1 px
        margin; None if none), and the warped column / row coordinates ``wx [W]``, ``wy [H]``."""
        wx = (np.float32(a) * self.ux + np.float32(b_level[0] + self.c)).astype(np.float32, copy=False)
        wy = (np.float32(a) * self.uy + np.float32(b_level[1] + self.c)).astype(np.float32, copy=False)
        w, h = self.size
        cols = np.flatnonzero((wx >= 1) & (wx <= w - 2))
        rows = np.flatnonzero((wy >= 1) & (wy <= h - 2))
        if cols.size == 0 or rows.size == 0:
            return None, wx, wy
        return (int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1), wx, wy

    def template_on(self, rect: tuple[int, int, int, int]) -> tuple | None:
        """``(T normalised [N], std of T, bias-projected steepest-descent images [3, N])`` on ``rect``; None if flat."""
        if rect not in self._template_cache:
            y0, y1, x0, x1 = rect
            t = np.ascontiguousarray(self.T[y0:y1, x0:x1])
            t_n = _normalised(t)
            if t_n is None:
                self._template_cache[rect] = None
            else:
                sd = self.sd[:, y0:y1, x0:x1].reshape(3, -1)
                t_sd = float(t.std()) + 1e-6
                sd = (sd - sd.mean(axis=1, keepdims=True)) / np.float32(t_sd)  # project out the bias, match T's normalisation
                self._template_cache[rect] = (t_n.ravel(), t_sd, np.ascontiguousarray(sd, dtype=np.float32))
        return self._template_cache[rect]


def _normalised(values: np.ndarray) -> np.ndarray | None:
    mean, sd = cv2.meanStdDev(values)
    sd = float(sd[0, 0])
    if not np.isfinite(sd) or sd < 1e-6:
        return None
    return (values - np.float32(mean[0, 0])) * np.float32(1.0 / sd)


def _residual(level: _Level, a: float, b_level: np.ndarray) -> tuple[np.ndarray, float, np.ndarray] | None:
    """Normalised residual ``I(W(x)) - T(x)`` on the overlap ``[N]``, the overlap share and the template's
    bias-projected steepest-descent images there ``[3, N]``; None if too small or flat."""
    rect, wx, wy = level.coverage(a, b_level)
    if rect is None:
        return None
    y0, y1, x0, x1 = rect
    n = (y1 - y0) * (x1 - x0)
    if n < 16:
        return None
    tmpl = level.template_on(rect)
    if tmpl is None:
        return None
    # the warp restricted to the rectangle: input position of rectangle pixel (i, j) = (wx[x0 + j], wy[y0 + i])
    m = np.array([[a, 0.0, float(wx[x0])], [0.0, a, float(wy[y0])]], dtype=np.float64)
    warped = cv2.warpAffine(level.I, m, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                            borderMode=cv2.BORDER_REPLICATE)
    i_n = _normalised(warped)
    if i_n is None:
        return None
    t_n, _, sd = tmpl
    return i_n.ravel() - t_n, n / float(level.T.size), sd


def zncc_of(level: _Level, a: float, b_level: np.ndarray) -> tuple[float, float]:
    """``(ZNCC, overlap share)`` of the two patches under ``(a, b)``; ZNCC = 1 - mean(r^2) / 2."""
    res = _residual(level, a, b_level)
    if res is None:
        return float("nan"), 0.0
    r, overlap, _ = res
    return 1.0 - 0.5 * float(np.dot(r, r)) / r.size, overlap


def _median(values: np.ndarray) -> float:
    """``np.median`` of a 1-D array (the same two middle elements for an even size), without its overhead."""
    n = values.size
    m = n // 2
    if n % 2:
        return float(np.partition(values, m)[m])
    part = np.partition(values, (m - 1, m))
    return 0.5 * (float(part[m - 1]) + float(part[m]))


def _huber_weights(r: np.ndarray) -> np.ndarray:
    ar = np.abs(r)
    scale = 1.4826 * _median(ar) + 1e-6
    k = np.float32(HUBER_K * scale)
    return np.minimum(np.float32(1.0), k / np.maximum(ar, np.float32(1e-12)))


def _solve3(hess: np.ndarray, grad: np.ndarray) -> np.ndarray | None:
    """``hess^-1 grad`` for a symmetric 3 x 3 system (cofactors, float64); None if singular."""
    (a, b, c), (_, e, f), (_, _, i) = hess.astype(np.float64).tolist()
    g0, g1, g2 = grad.astype(np.float64).tolist()
    c00, c01, c02 = e * i - f * f, c * f - b * i, b * f - c * e
    det = a * c00 + b * c01 + c * c02
    if not np.isfinite(det) or abs(det) <= 1e-300:
        return None
    c11, c12, c22 = a * i - c * c, b * c - a * f, a * e - b * b
    inv = 1.0 / det
    return np.array([(c00 * g0 + c01 * g1 + c02 * g2) * inv, (c01 * g0 + c11 * g1 + c12 * g2) * inv,
                     (c02 * g0 + c12 * g1 + c22 * g2) * inv])


def _iterate_level(level: _Level, a: float, b: np.ndarray, max_iter: int, cfg: LKConfig) -> tuple[float, np.ndarray, int, bool]:
    """IC-LK iterations at one level; ``b`` in finest-level px in and out."""
    for it in range(max_iter):
        b_l = b / level.f
        res = _residual(level, a, b_l)
        if res is None:
            return a, b, it, False
        r, _, sd = res
        sdw = sd * _huber_weights(r) if cfg.robust else sd
        hess = sdw @ sd.T
        grad = sdw @ r
        dp = _solve3(hess, grad)
        if dp is None or not np.isfinite(dp).all():
            return a, b, it, False
        da, db = 1.0 + dp[0], dp[1:3]
        if da <= 0.1:
            return a, b, it, False
        b = b - a * db * level.f / da
        a = a / da
        if abs(dp[0]) * level.half + float(np.hypot(*db)) < cfg.tolerance_px:
            return a, b, it + 1, True
    return a, b, max_iter, False


class _Prepared:
    """Both patches smoothed once, with their pyramid levels built on demand (shared by every start of a pair)."""

    def __init__(self, p1: np.ndarray, p2: np.ndarray, blur_sigma: float) -> None:
        if p1.shape != p2.shape or p1.ndim != 2:
            raise ValueError(f"patches must be two equal [H, W] grey images, got {p1.shape} and {p2.shape}")
        t = p1.astype(np.float32)
        i = p2.astype(np.float32)
        if blur_sigma > 0:
            t = cv2.GaussianBlur(t, (0, 0), blur_sigma)
            i = cv2.GaussianBlur(i, (0, 0), blur_sigma)
        self.blur_sigma = blur_sigma
        self.centre = (p1.shape[0] - 1) / 2.0
        self._images = [(t, i)]
        self._levels: dict[int, _Level] = {}

    def level(self, lev: int) -> _Level:
        if lev not in self._levels:
            while len(self._images) <= lev:
                t, i = self._images[-1]
                self._images.append((cv2.pyrDown(t), cv2.pyrDown(i)))
            t, i = self._images[lev]
            self._levels[lev] = _Level(t, i, float(2**lev), self.centre)
        return self._levels[lev]


def _refine_prepared(pp: _Prepared, h0: np.ndarray, cfg: LKConfig) -> LKResult:
    a, b = label_to_pixel(h0)
    if not (np.isfinite(a) and np.isfinite(b).all()):
        return LKResult(np.full(3, np.nan), float("nan"), 0.0, 0, False, False)
    total, converged = 0, False
    iters = tuple(cfg.iterations) + (cfg.iterations[-1],) * max(0, cfg.levels - len(cfg.iterations))
    for lev, n_iter in zip(range(cfg.levels - 1, -1, -1), iters):
        a, b, used, converged = _iterate_level(pp.level(lev), a, b, n_iter, cfg)
        total += used
    zncc, overlap = zncc_of(pp.level(0), a, b)
    ok = (
        np.isfinite(a) and np.isfinite(b).all() and np.isfinite(zncc)
        and 1 / cfg.max_zoom_ratio <= a <= cfg.max_zoom_ratio and overlap >= cfg.min_overlap
    )
    h = pixel_to_label(a, b) if ok else np.full(3, np.nan)
    return LKResult(h, zncc, overlap, total, converged, bool(ok))


def _score_prepared(pp: _Prepared, h: np.ndarray) -> tuple[float, float]:
    if not np.isfinite(h).all():
        return float("nan"), 0.0
    a, b = label_to_pixel(h)
    return zncc_of(pp.level(0), a, b)


def refine(p1: np.ndarray, p2: np.ndarray, h0: np.ndarray, cfg: LKConfig = LKConfig()) -> LKResult:
    """Refine the label ``h0`` between grey patches ``p1`` -> ``p2`` (same square size)."""
    return _refine_prepared(_Prepared(p1, p2, cfg.blur_sigma), h0, cfg)


def alignment_score(p1: np.ndarray, p2: np.ndarray, h: np.ndarray, blur_sigma: float = 1.0) -> tuple[float, float]:
    """``(ZNCC, overlap)`` of ``p1`` and ``p2`` under the label ``h`` (finest level, same pre-smoothing as :func:`refine`)."""
    if not np.isfinite(h).all():
        return float("nan"), 0.0
    return _score_prepared(_Prepared(p1, p2, blur_sigma), h)
