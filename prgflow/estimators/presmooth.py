"""Noise-adaptive pre-smoothing of the patches a trained network sees.

The shipped networks were trained on clean photographs.  Under sensor noise
their zoom collapses: on the paper's DA (Gaussian noise of sigma 20 / 255 per
channel) the ResNet4 large network's median zoom error grows from about 0.6 to
about 12 paper px, while blurring both patches a little first brings it back
to about 1 px (docs/robustness.md: "Noise-adaptive pre-smoothing", measured on
the validation photographs).  On clean pairs the same blur helps nothing and
costs accuracy at large zoom, so the blur is set from the pair's own noise:

    noise     = max over the two patches of Immerkaer's estimate (grey levels of 255)
    sigma     = max_sigma * clip((noise - start) / (full - start), 0, 1)
    p1, p2   -> both Gaussian-blurred with the same sigma (none when sigma == 0)

Immerkaer's estimator (J. Immerkaer, "Fast Noise Variance Estimation",
Computer Vision and Image Understanding 64(2), 1996) convolves the image with
the difference of two Laplacians ``[[1, -2, 1], [-2, 4, -2], [1, -2, 1]]``,
which cancels smooth structure, and reads the noise's standard deviation as
``sqrt(pi / 2) / (6 (W - 2)(H - 2)) * sum |I * N|``.  Texture leaks into it: a
clean photograph patch reads about 0.5 to 7 grey levels, the paper's DA about
12 to 15, the flight camera of ``prgflow fly --camera-noise`` about 3.4 to 4.5,
so ``start = 5`` leaves the clean sets and the flight camera almost untouched.

Both patches get the same sigma, so they stay matched.  Pure NumPy and OpenCV:
the shipped ONNX graph runs behind it without PyTorch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# ITU-R 601 luma, as the networks' grey input (prgflow.estimators.patches.match_channels)
_LUMA = np.array([0.299, 0.587, 0.114], np.float32)
_IMMERKAER_GAIN = np.sqrt(np.pi / 2.0) / 6.0


@dataclass(frozen=True)
class PreSmoothing:
    """The ramp from estimated noise (grey levels of 255) to the Gaussian blur sigma (patch px).

    The defaults were chosen on ``debian-photos:val`` (docs/robustness.md), never on the test photographs.
    """

    start: float = 5.0  # estimated noise at and below which nothing is blurred
    full: float = 10.0  # estimated noise at and above which the blur is max_sigma
    max_sigma: float = 1.0

    def __post_init__(self) -> None:
        if not (0 <= self.start < self.full) or not (self.max_sigma >= 0):
            raise ValueError(f"PreSmoothing needs 0 <= start < full and max_sigma >= 0, got {self}")

    def sigma(self, noise: np.ndarray) -> np.ndarray:
        """``[N]`` blur sigma (patch px) for ``[N]`` noise estimates (grey levels)."""
        ramp = (np.asarray(noise, np.float64) - self.start) / (self.full - self.start)
        return self.max_sigma * np.clip(np.nan_to_num(ramp, nan=0.0), 0.0, 1.0)


DEFAULT_PRESMOOTHING = PreSmoothing()


def luma(x: np.ndarray) -> np.ndarray:
    """``[N, H, W, C]`` float patches (C = 1 or 3) -> ``[N, H, W]`` float32 luma, same scale."""
    x = np.asarray(x, np.float32)
    return x[..., 0] if x.shape[-1] == 1 else x @ _LUMA


def noise_sigma(grey: np.ndarray) -> np.ndarray:
    """Immerkaer's noise standard deviation of each ``[N, H, W]`` image (same units as the pixels), ``[N]``."""
    g = np.asarray(grey, np.float32)
    if g.ndim != 3 or min(g.shape[1:]) < 3:
        raise ValueError(f"noise_sigma takes [N, H, W] images of at least 3 x 3 px, got shape {g.shape}")
    c = g[:, 1:-1, 1:-1]
    edges = g[:, :-2, 1:-1] + g[:, 2:, 1:-1] + g[:, 1:-1, :-2] + g[:, 1:-1, 2:]
    corners = g[:, :-2, :-2] + g[:, :-2, 2:] + g[:, 2:, :-2] + g[:, 2:, 2:]
    response = 4.0 * c - 2.0 * edges + corners
    return _IMMERKAER_GAIN * np.abs(response).mean(axis=(1, 2))


def pair_noise(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``[N]`` noise of each pair in grey levels of 255 (the larger of its two patches); patches float in [0, 1]."""
    return 255.0 * np.maximum(noise_sigma(luma(a)), noise_sigma(luma(b)))


def _blur(x: np.ndarray, sigma: float) -> np.ndarray:
    import cv2

    out = cv2.GaussianBlur(np.ascontiguousarray(x), (0, 0), sigmaX=float(sigma), borderType=cv2.BORDER_REFLECT_101)
    return out.reshape(x.shape)


def presmooth_pair(a: np.ndarray, b: np.ndarray, config: PreSmoothing = DEFAULT_PRESMOOTHING
                   ) -> tuple[np.ndarray, np.ndarray]:
    """``(a', b')``: ``[N, H, W, C]`` float32 patches in [0, 1], each pair blurred by its own sigma (module docstring).

    Pairs whose sigma is 0 are returned unchanged (the same values, bit for bit).
    """
    a = np.asarray(a, np.float32)
    b = np.asarray(b, np.float32)
    sigmas = config.sigma(pair_noise(a, b))
    if not np.any(sigmas > 0):
        return a, b
    a, b = a.copy(), b.copy()
    for i in np.flatnonzero(sigmas > 0):
        a[i] = _blur(a[i], sigmas[i])
        b[i] = _blur(b[i], sigmas[i])
    return a, b
