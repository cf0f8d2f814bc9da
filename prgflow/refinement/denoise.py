"""Noise-adaptive denoising of the patches the refinement aligns (a noisy pair only; a clean one is left as it is).

Under the paper's DA (Gaussian noise of sigma 20 / 255 on patches whose contrast it may have halved) the ZNCC of
the aligned patches is nearly flat in zoom, and Lucas-Kanade ends on a wrong zoom that correlates as well as the
true one (docs/robustness.md).  A Gaussian blur removes the noise and the fine detail that fixes the zoom together;
non-local means (A. Buades, B. Coll, J.-M. Morel, "A non-local algorithm for image denoising", CVPR 2005; OpenCV's
``fastNlMeansDenoising``) averages each pixel with pixels whose 7 x 7 neighbourhoods look alike, so texture stays.

Per pair: ``noise`` = the larger of the two patches' Immerkaer estimates
(:func:`prgflow.estimators.presmooth.noise_sigma`, grey levels of 255); above ``start`` both patches are
denoised with the filter strength ``h = strength x noise``.  A clean photograph patch reads 0.5-7 grey levels, the
paper's DA 14-19, a frame pair of ``prgflow fly --camera-noise`` about 0.6: the clean sets and the simulated flights
are left untouched.  ``start`` and ``strength`` were chosen on the validation photographs (``debian-photos:val``),
never on the test ones (docs/refinement.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Denoising:
    start: float = 10.0  # grey levels: pairs at or below this noise are left as they are
    strength: float = 0.6  # the non-local-means filter strength h, as a multiple of the pair's noise
    template_px: int = 7  # side of the neighbourhoods compared
    search_px: int = 21  # side of the window searched for similar neighbourhoods

    def __post_init__(self) -> None:
        if not (self.start >= 0 and self.strength > 0):
            raise ValueError(f"denoising needs start >= 0 and strength > 0, got {self.start}, {self.strength}")
        if self.template_px < 1 or self.template_px % 2 == 0 or self.search_px < self.template_px or self.search_px % 2 == 0:
            raise ValueError(f"denoising windows must be odd, search >= template; got {self.template_px}, {self.search_px}")


def pair_noise_levels(v1: np.ndarray, v2: np.ndarray) -> np.ndarray:
    """``[N]`` noise of each pair of uint8 ``[N, H, W]`` patches, in grey levels (the larger of its two)."""
    from prgflow.estimators.presmooth import noise_sigma

    return np.maximum(noise_sigma(v1.astype(np.float32)), noise_sigma(v2.astype(np.float32)))


def denoise_pairs(v1: np.ndarray, v2: np.ndarray, config: Denoising) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(w1, w2, denoised [N] bool)``: the uint8 ``[N, H, W]`` patches with every noisy pair denoised."""
    import cv2

    noise = pair_noise_levels(v1, v2)
    noisy = noise > config.start
    w1, w2 = v1.copy(), v2.copy()
    for k in np.flatnonzero(noisy):
        h = float(config.strength * noise[k])
        for src, dst in ((v1, w1), (v2, w2)):
            dst[k] = cv2.fastNlMeansDenoising(np.ascontiguousarray(src[k]), None, h=h,
                                              templateWindowSize=config.template_px, searchWindowSize=config.search_px)
    return w1, w2, noisy
