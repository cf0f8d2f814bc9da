"""Pair synthesis exactly as docs/protocol.md ("Pair synthesis") pins it down.

    1. a random 300 x 300 crop ``I1`` of an image (short side >= 300),
    2. ``h = [s, tx, ty]`` uniform in ``+-gamma``,
    3. ``H = [[1+s, 0, tx], [0, 1+s, ty], [0, 0, 1]]`` in the normalised
       coordinates of the 300 x 300 crop (one unit = 150 px),
    4. ``I2 = warp(I1, H)`` (convention of :mod:`prgflow.geometry.warps`:
       content of ``I1`` at ``x`` appears in ``I2`` at ``H x``; outside the crop
       is black, as in the authors' pipeline),
    5. ``P1``, ``P2`` = centre 128 x 128 of ``I1``, ``I2``.

Only the centre of ``I2`` is ever rendered (one ``warpAffine`` straight into a
128 x 128 output), which is what makes on-the-fly synthesis cheap.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from prgflow.data.augment import AugmentConfig, augment
from prgflow.errors import InputError

GAMMAS: dict[str, tuple[float, float, float]] = {
    "gamma1": (0.25, 0.20, 0.20),  # in-domain
    "gamma2": (0.50, 0.40, 0.40),  # out-of-domain (twice gamma1)
    # the motion of a simulated flight's pairs (prgflow fly, 4 frames apart at 90 Hz): the oracle's
    # labels over the five trajectories have |s| <= 0.011 and |t| <= 0.25, medians 0.001 / 0.02-0.05
    "flight": (0.01, 0.20, 0.20),
}

CROP_SIZE = 300
PATCH_SIZE = 128
PATCH_RATIO = PATCH_SIZE / CROP_SIZE  # patch-normalised u -> crop-normalised: x = ratio * u


def resolve_gamma(gamma: str | tuple[float, float, float] | list[float]) -> tuple[float, float, float]:
    if isinstance(gamma, str):
        if gamma not in GAMMAS:
            raise InputError(f"unknown gamma {gamma!r}; use one of {sorted(GAMMAS)} or three numbers")
        return GAMMAS[gamma]
    g = tuple(float(x) for x in gamma)
    if len(g) != 3 or any(x < 0 for x in g):
        raise InputError(f"gamma must be three non-negative numbers [s, tx, ty], got {gamma!r}")
    if g[0] >= 1 or g[1] > 1 or g[2] > 1:  # 1 + s <= 0 folds the image; |t| > 1 shifts the patch out of the crop
        raise InputError(f"gamma {gamma!r} is out of range: s must be < 1 (the zoom 1 + s stays positive) and tx, ty "
                         "<= 1 (half the 300 px crop); the paper's are gamma1 [0.25, 0.2, 0.2] and gamma2 [0.5, 0.4, 0.4]")
    return g  # type: ignore[return-value]


@dataclass(frozen=True)
class PairConfig:
    gamma: tuple[float, float, float] = GAMMAS["gamma1"]
    crop_size: int = CROP_SIZE
    patch_size: int = PATCH_SIZE
    da: AugmentConfig | None = None  # None = clean pairs


def crop_warp_pixel_matrix(h: np.ndarray, crop_size: int) -> np.ndarray:
    """2x3 pixel-coordinate affine of the crop warp ``H(h)`` (source -> destination)."""
    s, tx, ty = (float(x) for x in h)
    half = crop_size / 2
    c = half - 0.5  # pixel coordinate of the crop centre (pixel-centre convention)
    # x_pix = half * u + c; the warp u' = (1+s) u + tx becomes x' = (1+s)(x - c) + c + half * tx
    return np.array([[1 + s, 0, (-(1 + s) * c + c + half * tx)], [0, 1 + s, (-(1 + s) * c + c + half * ty)]])


def synthesize_pair(
    image: np.ndarray, h: np.ndarray, crop_xy: tuple[int, int], cfg: PairConfig = PairConfig()
) -> tuple[np.ndarray, np.ndarray]:
    """``(P1, P2)`` RGB uint8 patches for a known label ``h`` and crop corner ``crop_xy``."""
    cs, ps = cfg.crop_size, cfg.patch_size
    x0, y0 = crop_xy
    if image.shape[0] < y0 + cs or image.shape[1] < x0 + cs:
        raise InputError(f"crop at {crop_xy} of size {cs} does not fit an image of shape {image.shape}")
    crop = image[y0 : y0 + cs, x0 : x0 + cs]
    off = (cs - ps) // 2
    p1 = np.ascontiguousarray(crop[off : off + ps, off : off + ps])
    m = crop_warp_pixel_matrix(h, cs)
    m[:, 2] -= off  # render only the centre patch of I2
    p2 = cv2.warpAffine(crop, m, (ps, ps), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return p1, p2


def sample_pair(
    image: np.ndarray,
    rng: np.random.Generator,
    cfg: PairConfig = PairConfig(),
    da_rng: np.random.Generator | None = None,
    h: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A random pair from ``image`` (short side >= crop): ``(P1, P2, h)``; DA if configured.

    ``da_rng`` (default: ``rng``) draws the augmentation, so that a clean and an
    augmented set can share crops and labels exactly.  ``h`` (default: uniform
    in ``+-gamma``) fixes the label.
    """
    cs = cfg.crop_size
    hgt, wid = image.shape[:2]
    if hgt < cs or wid < cs:
        raise InputError(f"image of {wid}x{hgt} px is smaller than the {cs}x{cs} crop; upscale it first")
    if h is None:
        gamma = np.asarray(cfg.gamma)
        h = rng.uniform(-gamma, gamma)
    crop_xy = (int(rng.integers(0, wid - cs + 1)), int(rng.integers(0, hgt - cs + 1)))
    p1, p2 = synthesize_pair(image, h, crop_xy, cfg)
    if cfg.da is not None and cfg.da.strength > 0:
        da_rng = rng if da_rng is None else da_rng
        p1 = augment(p1, da_rng, cfg.da)
        p2 = augment(p2, da_rng, cfg.da)
    return p1, p2, h


def to_grey(patch: np.ndarray) -> np.ndarray:
    """RGB uint8 ``[..., H, W, 3]`` -> grey ``[..., H, W, 1]`` (ITU-R 601 luma, as OpenCV)."""
    if patch.shape[-1] == 1:
        return patch
    flat = patch.reshape(-1, *patch.shape[-3:])
    out = np.stack([cv2.cvtColor(p, cv2.COLOR_RGB2GRAY) for p in flat])[..., None]
    return out.reshape(*patch.shape[:-1], 1)


def stack_pair(p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """``[..., H, W, C]`` twice -> ``[..., H, W, 2C]`` (P1 channels first)."""
    return np.concatenate([p1, p2], axis=-1)
