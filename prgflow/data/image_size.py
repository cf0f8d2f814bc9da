"""Image size rules shared by every image source."""

from __future__ import annotations

import cv2
import numpy as np


def ensure_min_side(img: np.ndarray, min_side: int) -> np.ndarray:
    """Upscale (keeping aspect) so that the short side is at least ``min_side``."""
    short = min(img.shape[:2])
    if short >= min_side:
        return img
    f = min_side / short
    size = (max(min_side, round(img.shape[1] * f)), max(min_side, round(img.shape[0] * f)))
    return cv2.resize(img, size, interpolation=cv2.INTER_CUBIC)
