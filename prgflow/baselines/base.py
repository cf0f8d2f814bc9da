"""What every classical baseline shares: input checks, grey conversion, a name card.

Convention:
    ``estimate(p1, p2)`` takes two 128 x 128 patches (grey ``[128, 128]`` /
    ``[128, 128, 1]`` or RGB ``[128, 128, 3]``, uint8, or float in [0, 1]) cut
    as in :mod:`prgflow.data.pairs` and returns the label ``h = [s, tx, ty]``
    of the crop warp: content of ``P1`` at patch pixel ``x1`` appears in ``P2``
    at ``x2 = (1 + s)(x1 - c) + c + 150 [tx, ty]``, ``c`` = patch centre
    (see :mod:`prgflow.baselines.fit`).  A baseline that cannot estimate
    returns ``[nan, nan, nan]``, never zeros.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from prgflow.errors import InputError

NAN3 = np.full(3, np.nan)


@dataclass(frozen=True)
class BaselineCard:
    """Who a baseline is: the paper's row, and what actually runs here."""

    name: str  # registry key, e.g. "surf"
    paper_name: str  # the row of the paper's TradMethods table ("" if not in it)
    algorithm: str  # what runs here, in words (OpenCV functions named)
    substitute: str = ""  # non-empty when the paper's method is unavailable: why and what stands in


@lru_cache(maxsize=8)
def hanning_window(height: int, width: int) -> np.ndarray:
    return cv2.createHanningWindow((width, height), cv2.CV_32F)


def phase_correlation_shift(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    """Global shift ``(dx, dy)`` px of ``b``'s content relative to ``a`` (Hanning-windowed) and the peak response."""
    (dx, dy), resp = cv2.phaseCorrelate(a.astype(np.float32), b.astype(np.float32), hanning_window(*a.shape[:2]))
    return np.array([dx, dy]), float(resp)


def as_grey_patch(patch: np.ndarray, which: str = "patch") -> np.ndarray:
    """Validate one patch and return it as a contiguous ``[H, W]`` uint8 grey image."""
    if not isinstance(patch, np.ndarray):
        raise InputError(f"{which} must be a NumPy array, got {type(patch).__name__}")
    p = patch
    if p.ndim == 3 and p.shape[-1] in (1, 3):
        pass
    elif p.ndim != 2:
        raise InputError(f"{which} must be [H, W], [H, W, 1] or [H, W, 3], got shape {p.shape}")
    if p.shape[0] < 16 or p.shape[1] < 16:
        raise InputError(f"{which} of {p.shape[1]}x{p.shape[0]} px is too small; give 128 x 128 patches")
    if p.dtype == np.uint8:
        pass
    elif p.dtype in (np.float32, np.float64):
        if not np.isfinite(p).all():
            raise InputError(f"{which} contains NaN or inf")
        if p.min() < 0.0 or p.max() > 255.0:  # e.g. zero-centred data: clipping would silently misread it
            raise InputError(f"{which} holds float values in [{p.min():.4g}, {p.max():.4g}]; give float patches in [0, 1] "
                             "(or uint8 0..255)")
        p = np.clip(np.round(p * 255.0 if p.max() <= 1.0 else p), 0, 255).astype(np.uint8)
    else:
        raise InputError(f"{which} has dtype {p.dtype}; give uint8 (0..255) or float (0..1) patches")
    if p.ndim == 3 and p.shape[-1] == 3:
        p = cv2.cvtColor(np.ascontiguousarray(p), cv2.COLOR_RGB2GRAY)
    elif p.ndim == 3:
        p = p[..., 0]
    return np.ascontiguousarray(p)


class Baseline:
    """Base class: subclasses set ``card`` and implement ``estimate_grey``."""

    card: BaselineCard

    def estimate_grey(self, g1: np.ndarray, g2: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def estimate(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        """``[s, tx, ty]`` (float64) between two patches; NaN = no estimate."""
        g1, g2 = as_grey_patch(p1, "P1"), as_grey_patch(p2, "P2")
        if g1.shape != g2.shape:
            raise InputError(f"P1 {g1.shape} and P2 {g2.shape} must have the same size")
        out = np.asarray(self.estimate_grey(g1, g2), dtype=np.float64)
        if out.shape != (3,):
            raise AssertionError(f"{self.card.name} returned shape {out.shape}")
        return out if np.isfinite(out).all() else NAN3.copy()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.card.name!r})"
