"""Procedural natural-looking images, seeded, for unlimited training data.

Three generators, mixed at random: dead leaves (occluding discs, the classic
model of natural-image statistics), 1/f ("pink") noise with colour, and
oriented textures (sums of gratings with 1/f amplitudes).  Each returns an
``H x W x 3`` uint8 RGB image.
"""

from __future__ import annotations

import cv2
import numpy as np


def _pink_noise(rng: np.random.Generator, size: int, beta: float) -> np.ndarray:
    fy = np.fft.fftfreq(size)[:, None]
    fx = np.fft.rfftfreq(size)[None, :]
    f = np.sqrt(fx * fx + fy * fy)
    f[0, 0] = 1.0
    spec = (rng.normal(size=f.shape) + 1j * rng.normal(size=f.shape)) / f ** (beta / 2)
    spec[0, 0] = 0
    img = np.fft.irfft2(spec, s=(size, size))
    img -= img.min()
    return img / max(img.max(), 1e-9)


def pink_noise_image(rng: np.random.Generator, size: int = 512) -> np.ndarray:
    beta = rng.uniform(1.6, 2.6)
    chans = []
    base = _pink_noise(rng, size, beta)
    for _ in range(3):
        chans.append(0.7 * base + 0.3 * _pink_noise(rng, size, beta))
    img = np.stack(chans, axis=-1)
    # contrast-stretch to the full range (1st..99th percentile)
    p1, p99 = np.percentile(img, [1, 99])
    img = np.clip((img - p1) / max(p99 - p1, 1e-9), 0, 1)
    lo, hi = rng.uniform(0, 0.15), rng.uniform(0.85, 1.0)
    return np.clip((lo + (hi - lo) * img) * 255, 0, 255).astype(np.uint8)


def dead_leaves_image(rng: np.random.Generator, size: int = 512, n_discs: int = 1500) -> np.ndarray:
    img = np.full((size, size, 3), rng.integers(0, 256, 3), dtype=np.uint8)
    # radii from a power law r^-3 between r_min and r_max (scale invariance)
    r_min, r_max = 4.0, size / 3
    u = rng.uniform(size=n_discs)
    radii = (r_min**-2 + u * (r_max**-2 - r_min**-2)) ** -0.5
    for r in np.sort(radii)[::-1]:  # large leaves first, small ones occlude them
        c = tuple(int(x) for x in rng.integers(0, size, 2))
        colour = tuple(int(x) for x in rng.integers(0, 256, 3))
        if rng.uniform() < 0.7:
            cv2.circle(img, c, int(r), colour, -1, lineType=cv2.LINE_AA)
        else:
            w, h = int(r * rng.uniform(0.5, 2)), int(r * rng.uniform(0.5, 2))
            box = ((float(c[0]), float(c[1])), (float(w), float(h)), float(rng.uniform(0, 180)))
            pts = cv2.boxPoints(box).astype(np.int32)
            cv2.fillConvexPoly(img, pts, colour, lineType=cv2.LINE_AA)
    tex = (_pink_noise(rng, size, 2.0)[..., None] - 0.5) * rng.uniform(10, 50)
    return np.clip(img.astype(np.float32) + tex, 0, 255).astype(np.uint8)


def grating_texture_image(rng: np.random.Generator, size: int = 512, n_waves: int = 24) -> np.ndarray:
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    acc = np.zeros((size, size, 3), np.float32)
    for _ in range(n_waves):
        f = rng.uniform(1.0, size / 6)
        theta = rng.uniform(0, np.pi)
        phase = rng.uniform(0, 2 * np.pi)
        wave = np.sin(2 * np.pi * f / size * (xx * np.cos(theta) + yy * np.sin(theta)) + phase) / f
        acc += wave[..., None] * rng.uniform(0.2, 1.0, 3)
    acc -= acc.min()
    acc /= max(acc.max(), 1e-9)
    return (acc * 255).astype(np.uint8)


GENERATORS = (dead_leaves_image, pink_noise_image, grating_texture_image)
WEIGHTS = (0.5, 0.3, 0.2)


def procedural_image(seed: int, size: int = 512) -> np.ndarray:
    """One procedural RGB image, fully determined by ``seed``."""
    rng = np.random.default_rng(seed)
    gen = GENERATORS[rng.choice(len(GENERATORS), p=WEIGHTS)]
    return gen(rng, size)
