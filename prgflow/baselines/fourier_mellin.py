"""FFT alignment: the Fourier-Mellin method of Reddy & Chatterji (1996).

1. The magnitude of the Fourier transform is translation-invariant, and a zoom
   ``z`` of the image shrinks it by ``1 / z`` (Reddy & Chatterji Eq. 9-10).
2. In log-polar coordinates ``(log r, theta)`` of that magnitude a zoom is a
   shift ``-log z`` along ``log r`` (their Eq. 11); phase correlation (their
   Eq. 3-4, ``cv2.phaseCorrelate``) finds it with sub-pixel accuracy.  The
   rotation it finds along ``theta`` is ignored: the model has none.
3. ``P1`` is zoomed by ``z`` about the patch centre and phase-correlated with
   ``P2`` for the remaining translation.  (Not in the paper: step 2 is run once
   more on the zoomed ``P1`` to pick up the residual zoom.)

The magnitude spectra are high-pass filtered with Reddy & Chatterji's
``H = (1 - X)(2 - X)``, ``X = cos(pi xi) cos(pi eta)`` (their Sec. IV), which
suppresses the low-frequency lobe that otherwise dominates the log-polar image.

Convention: shifts and zooms in patch pixels about the patch centre, converted
to the label by :func:`prgflow.baselines.fit.pixel_model_to_label`.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from prgflow.baselines.base import NAN3, Baseline, BaselineCard, hanning_window, phase_correlation_shift
from prgflow.baselines.fit import PATCH_CENTRE, pixel_model_to_label


@dataclass(frozen=True)
class FourierMellinConfig:
    n_theta: int = 180  # angular samples of the half-plane that matters (spectrum is symmetric)
    n_rho: int = 256  # log-radius samples
    min_response: float = 0.02  # phase-correlation peak below this -> no estimate
    min_std: float = 1.0  # grey levels; a flatter patch has no spectrum to align
    refinements: int = 1  # re-run step 2 on zoomed P1 vs P2 for the residual zoom


def _highpass(n: int) -> np.ndarray:
    f = np.linspace(-0.5, 0.5, n, endpoint=False)
    x = np.outer(np.cos(np.pi * f), np.cos(np.pi * f))
    return ((1.0 - x) * (2.0 - x)).astype(np.float32)


class FourierMellinBaseline(Baseline):
    card = BaselineCard(
        "fft",
        "FFT Aligment",
        "Fourier-Mellin (Reddy & Chatterji 1996): high-passed |FFT|, cv2.warpPolar(WARP_POLAR_LOG), "
        "cv2.phaseCorrelate for zoom, then for translation",
    )

    def __init__(self, cfg: FourierMellinConfig = FourierMellinConfig()) -> None:
        self.cfg = cfg
        self._highpass: dict[int, np.ndarray] = {}

    def _log_polar_magnitude(self, g: np.ndarray, win: np.ndarray, hp: np.ndarray) -> np.ndarray:
        f = np.fft.fftshift(np.abs(np.fft.fft2(g * win))).astype(np.float32) * hp
        n = g.shape[0]
        lp = cv2.warpPolar(
            f,
            (self.cfg.n_rho, 2 * self.cfg.n_theta),
            (n / 2.0, n / 2.0),
            n / 2.0,
            cv2.WARP_POLAR_LOG | cv2.INTER_LINEAR,
        )
        return lp[: self.cfg.n_theta]  # 0..pi: the magnitude of a real image is point-symmetric

    @staticmethod
    def _zoom(a: np.ndarray, zoom: float) -> np.ndarray:
        c = PATCH_CENTRE
        m = np.array([[zoom, 0, c - zoom * c], [0, zoom, c - zoom * c]], dtype=np.float64)
        return cv2.warpAffine(a, m, (a.shape[1], a.shape[0]), flags=cv2.INTER_LINEAR)

    def estimate_grey(self, g1: np.ndarray, g2: np.ndarray) -> np.ndarray:
        if g1.shape[0] != g1.shape[1]:
            return NAN3
        a, b = g1.astype(np.float32), g2.astype(np.float32)
        if a.std() < self.cfg.min_std or b.std() < self.cfg.min_std:
            return NAN3
        win = hanning_window(*a.shape)
        hp = self._highpass.setdefault(a.shape[0], _highpass(a.shape[0]))
        lp2 = self._log_polar_magnitude(b, win, hp)
        m = self.cfg.n_rho / np.log(a.shape[0] / 2.0)  # columns per unit of log radius
        zoom, a_zoomed = 1.0, a
        for _ in range(1 + self.cfg.refinements):
            lp1 = self._log_polar_magnitude(a_zoomed, win, hp)
            (d_rho, _d_theta), resp = cv2.phaseCorrelate(lp1, lp2)
            if resp < self.cfg.min_response:
                return NAN3
            zoom *= float(np.exp(-d_rho / m))  # spectrum shrinks by 1/zoom: shift of -log(zoom)
            a_zoomed = self._zoom(a, zoom)
        (tx, ty), resp_t = phase_correlation_shift(a_zoomed, b)
        if resp_t < self.cfg.min_response:
            return NAN3
        return pixel_model_to_label(zoom - 1.0, np.array([tx, ty]))
