"""Global start search: the ZNCC of the two patches over every shift, for a grid of zooms (pure NumPy/OpenCV math).

Lucas-Kanade converges from within about 8 paper px of the truth (docs/robustness.md, "Start in basin"). Under
large motion (gamma2: zoom 0.5..1.5, shifts up to 60 px of a 128 px patch) or the paper's DA a network's start is
often farther than that, so the refinement needs starts that do not come from the network. This module finds them
by brute force at a coarse pyramid level: for each zoom ``a`` of a grid, the second patch is resampled into the
first patch's frame with that zoom, and the zero-mean normalised cross-correlation (ZNCC) of the two over their
overlap is computed for every integer shift at once, with the masked correlation of Padfield ("Masked object
registration in the Fourier domain", IEEE TIP 21(5), 2012, eq. 9-11): six correlations of the images, their
squares and their validity masks, each a product of FFTs. Shifts whose overlap is below ``min_overlap`` of the
patch are left out, so a high score on a sliver of overlap never wins. The best peaks over all zooms are the
starts.

Coordinates (as :mod:`prgflow.refinement.lucas_kanade`): patch pixel ``x`` (top-left pixel centre at 0), centred
``u = x - c`` with ``c = 63.5`` for a 128 px patch; the warp is ``u2 = a u1 + b`` with ``a = 1 + s`` and
``b = 150 [tx, ty]`` px (label ``h = [s, tx, ty]`` of :mod:`prgflow.data.pairs`). At pyramid level ``l``,
``u_l = u / 2^l`` and ``b_l = b / 2^l``.

Derivation of the shift: resample P2 into P1's frame with the zoom alone, ``W(u) = P2(a u + c)``. Under the warp
``(a, b)``, ``P1(u1) = P2(a u1 + b) = W(u1 + b / a)``, so P1 matches W shifted by ``d = b / a``; the correlation
peak at ``d`` gives ``b = a d``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import fft as sfft

from prgflow.refinement.lucas_kanade import pixel_to_label


@dataclass(frozen=True)
class SearchConfig:
    level: int = 1  # pyramid level searched: 1 = 64 px for a 128 px patch
    zoom_min: float = 0.5  # a = 1 + s; the grid spans gamma2's zooms (s in [-0.5, 0.5])
    zoom_max: float = 1.5
    zoom_count: int = 13  # log-spaced: neighbours 9.6 % apart, so the nearest is within 4.7 % (4.3 paper px)
    min_overlap: float = 0.25  # a shift must overlap at least this share of the patch (as LKConfig.min_overlap)
    starts: int = 3  # best peaks returned, each from another zoom

    def zooms(self) -> np.ndarray:
        return np.exp(np.linspace(np.log(self.zoom_min), np.log(self.zoom_max), self.zoom_count))


@dataclass(frozen=True)
class SearchStart:
    h: np.ndarray  # [3] label [s, tx, ty]
    score: float  # ZNCC over the overlap at the searched level, [-1, 1]


def _correlate(fa: np.ndarray, fb: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``sum_x a(x) b(x + d)`` for every shift ``d`` (index ``d mod P``) from the real FFTs of ``a`` and ``b``."""
    return sfft.irfft2(np.conj(fa) * fb, shape)


class _Template:
    """FFTs of the template (P1 at the searched level), its square and its mask, per padded size."""

    def __init__(self, t: np.ndarray) -> None:
        self.t = t.astype(np.float64)
        self._by_size: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def spectra(self, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if size not in self._by_size:
            shape = (size, size)
            self._by_size[size] = (sfft.rfft2(self.t, shape), sfft.rfft2(np.ones_like(self.t), shape),
                                   sfft.rfft2(self.t * self.t, shape))
        return self._by_size[size]


def masked_zncc(template: _Template, image: np.ndarray, mask: np.ndarray, min_count: float) -> np.ndarray:
    """ZNCC of the template and ``image`` (valid where ``mask`` is 1) over their overlap, for every shift ``d``:
    ``[P, P]``, entry ``d mod P``; -2 where the overlap has fewer than ``min_count`` pixels or either side is flat."""
    n = template.t.shape[0]
    size = sfft.next_fast_len(n + image.shape[0], real=True)
    shape = (size, size)
    ft, fm, ft2 = template.spectra(size)
    fmask, fimg, fimg2 = (sfft.rfft2(x, shape) for x in (mask, image * mask, image * image * mask))
    count = _correlate(fm, fmask, shape)
    s_t, s_i = _correlate(ft, fmask, shape), _correlate(fm, fimg, shape)
    s_tt, s_ii, s_ti = _correlate(ft2, fmask, shape), _correlate(fm, fimg2, shape), _correlate(ft, fimg, shape)
    ok = count >= min_count
    safe = np.where(ok, count, 1.0)
    var_t, var_i = s_tt - s_t * s_t / safe, s_ii - s_i * s_i / safe
    ok &= (var_t > 1e-6 * safe) & (var_i > 1e-6 * safe)
    return np.where(ok, (s_ti - s_t * s_i / safe) / np.sqrt(np.maximum(var_t * var_i, 1e-30)), -2.0)


def _resampled(image: np.ndarray, a: float, centre: float) -> tuple[np.ndarray, np.ndarray, float]:
    """``W(u) = image(a u + centre)`` on a canvas that holds all of ``image`` (``n / a`` px), its validity mask,
    and the canvas centre ``cm`` (canvas pixel ``j`` is ``u = j - cm``)."""
    n = image.shape[0]
    m = int(np.ceil(n / a)) + 2
    cm = (m - 1) / 2.0
    warp = np.array([[a, 0.0, centre - a * cm], [0.0, a, centre - a * cm]])
    w = cv2.warpAffine(image, warp, (m, m), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                       borderMode=cv2.BORDER_CONSTANT, borderValue=0).astype(np.float64)
    src = a * (np.arange(m) - cm) + centre
    inside = (src >= 0) & (src <= n - 1)
    mask = (inside[:, None] & inside[None, :]).astype(np.float64)
    return w * mask, mask, cm


def search_starts(template: np.ndarray, image: np.ndarray, centre: float, factor: float,
                  cfg: SearchConfig = SearchConfig()) -> list[SearchStart]:
    """The ``cfg.starts`` best starts for P1 -> P2, best first, one per zoom.

    ``template`` and ``image`` are P1 and P2 (same square size, float) at the searched pyramid level, ``centre``
    their centre in that level's pixels and ``factor`` = 2^level (finest-level px per level px)."""
    n = template.shape[0]
    tmpl = _Template(template)
    peaks: list[tuple[float, float, np.ndarray]] = []
    for a in cfg.zooms():
        w, mask, cm = _resampled(image, float(a), centre)
        score = masked_zncc(tmpl, w, mask, cfg.min_overlap * n * n)
        size = score.shape[0]
        k = int(np.argmax(score))
        iy, ix = divmod(k, size)
        d = np.array([ix if ix < size // 2 else ix - size, iy if iy < size // 2 else iy - size], dtype=np.float64)
        # canvas pixel j = x + d holds u = j - cm = (x - centre) + b_l / a  =>  b_l = a (d + centre - cm)
        b = float(a) * (d + centre - cm) * factor
        peaks.append((float(score[iy, ix]), float(a), b))
    peaks.sort(key=lambda p: -p[0])
    return [SearchStart(pixel_to_label(a, b), s) for s, a, b in peaks[: cfg.starts] if s > -2.0]
