"""Photometric data augmentation ("DA") after the authors' code.

Each image of a pair is perturbed independently, in this order, each step
clipped to [0, 255] (docs/protocol.md, "Data augmentation"):

    brightness  + U(-20, 20) * k                    (of 255)
    contrast    (x - mean) * U(1 - 0.5 k, 1 + 0.5 k) + mean
    hue         + U(-0.5, 0.5) * k of the hue circle (TensorFlow units)
    saturation  * U(1 - 0.5 k, 1 + 0.5 k)
    gamma       255 (x / 255) ^ U(1 - 0.1 k, 1 + 0.1 k)
    noise       + N(0, (20 k)^2)                    (of 255)

``k`` is the strength: 0 = no augmentation, 1 = the paper's.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class AugmentConfig:
    strength: float = 1.0
    brightness: float = 20.0
    contrast: float = 0.5
    hue: float = 0.5
    saturation: float = 0.5
    gamma: float = 0.1
    noise_sigma: float = 20.0


def augment(image: np.ndarray, rng: np.random.Generator, cfg: AugmentConfig = AugmentConfig()) -> np.ndarray:
    """Perturb one ``H x W x 3`` RGB uint8 image; returns uint8."""
    k = cfg.strength
    if k <= 0:
        return image
    x = image.astype(np.float32)
    x = np.clip(x + rng.uniform(-cfg.brightness, cfg.brightness) * k, 0, 255)
    mean = x.mean(axis=(0, 1), keepdims=True)
    x = np.clip((x - mean) * rng.uniform(1 - cfg.contrast * k, 1 + cfg.contrast * k) + mean, 0, 255)
    hsv = cv2.cvtColor(x / 255.0, cv2.COLOR_RGB2HSV)  # float: H in [0, 360), S, V in [0, 1]
    hsv[..., 0] = np.mod(hsv[..., 0] + rng.uniform(-cfg.hue, cfg.hue) * k * 360.0, 360.0)
    hsv[..., 1] = np.clip(hsv[..., 1] * rng.uniform(1 - cfg.saturation * k, 1 + cfg.saturation * k), 0, 1)
    x = np.clip(cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB) * 255.0, 0, 255)
    x = 255.0 * (x / 255.0) ** rng.uniform(1 - cfg.gamma * k, 1 + cfg.gamma * k)
    x = x + rng.normal(0.0, cfg.noise_sigma * k, size=x.shape).astype(np.float32)
    return np.clip(x, 0, 255).round().astype(np.uint8)
