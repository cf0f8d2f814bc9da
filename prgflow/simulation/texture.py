"""The ground texture the simulated drone flies over.

A large grey image laid on the world plane ``z = 0``, tiled from the embedded
photographs (real image statistics) and procedural textures (dead leaves, 1/f
noise, gratings), blended with raised-cosine feathering so that no seam is a
hard edge.  It is several metres wide and covers the flying volume plus a
margin wider than the largest camera footprint, so the camera never sees its
edge (``tests/test_simulation.py`` checks that for every trajectory).

Convention:
    texture pixel ``(u, v)`` (column, row; integer = pixel centre, OpenCV) lies
    at world ``X = x_min + u * mpp``, ``Y = y_max - v * mpp``, ``Z = 0`` (metres,
    world z up): image rows run towards -Y ("north up").  ``world_from_texture``
    is that map as a 3x3 matrix onto ``(X, Y, 1)``.  Pyramid level ``L`` (each
    level a ``cv2.pyrDown``, whose output pixel ``i`` is centred on input pixel
    ``2i``) has ``world_from_texture @ diag(2^L, 2^L, 1)``.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass

import cv2
import numpy as np

from prgflow.data.procedural import procedural_image
from prgflow.data.sources import build_source
from prgflow.errors import ConfigError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TextureConfig:
    """Ground texture size, resolution and content (all lengths in metres)."""

    # x_min, x_max, y_min, y_max: the 6 x 5.5 m flying volume plus 1.6 m on each side
    # (footprint half-diagonal at 2.5 m altitude and 15 deg tilt is about 1.2 m)
    extent_m: tuple[float, float, float, float] = (-4.6, 4.6, -4.35, 4.35)
    metres_per_pixel: float = 0.002  # 2 mm: the camera at 1 m sees 0.49 mm per pixel
    tile_m: float = 0.8  # ground size of one photograph / procedural tile
    overlap: float = 0.25  # feathered overlap between neighbouring tiles (share of tile_m)
    photo_share: float = 0.6  # share of tiles that are real photographs
    n_procedural: int = 12  # distinct procedural images (reused with random crops/rotations)
    photos: str = "embedded:all"  # image source spec (prgflow.data.build_source)
    seed: int = 0

    def __post_init__(self) -> None:
        x0, x1, y0, y1 = self.extent_m
        if not (x1 > x0 and y1 > y0):
            raise ConfigError(f"texture extent {self.extent_m} must be (x_min, x_max, y_min, y_max) with max > min")
        if self.metres_per_pixel <= 0 or self.tile_m <= 0:
            raise ConfigError("texture metres_per_pixel and tile_m must be positive")
        if not 0 <= self.photo_share <= 1:
            raise ConfigError(f"photo_share must lie in [0, 1], got {self.photo_share}")


@dataclass
class GroundTexture:
    """A texture pyramid (level 0 = full resolution) and its placement on the ground."""

    levels: list[np.ndarray]  # grey uint8, level L is 2^L times coarser
    world_from_texture: np.ndarray  # [3, 3] level-0 texture pixel -> (X, Y, 1)
    config: TextureConfig

    @property
    def metres_per_pixel(self) -> float:
        return self.config.metres_per_pixel

    def world_from_level(self, level: int) -> np.ndarray:
        """``world_from_texture`` of pyramid level ``level`` (see module convention)."""
        return self.world_from_texture @ np.diag([2.0**level, 2.0**level, 1.0])

    def contains(self, xy: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """Whether world points ``xy [..., 2]`` lie inside the texture (by ``margin_m``)."""
        x0, x1, y0, y1 = self.config.extent_m
        xy = np.asarray(xy)
        return (
            (xy[..., 0] >= x0 + margin_m)
            & (xy[..., 0] <= x1 - margin_m)
            & (xy[..., 1] >= y0 + margin_m)
            & (xy[..., 1] <= y1 - margin_m)
        )


def _feather(n: int, ramp: int) -> np.ndarray:
    """1D raised-cosine weight: 0 at the ends, 1 in the middle, ``ramp`` px ramps."""
    w = np.ones(n, np.float32)
    if ramp > 0:
        r = 0.5 - 0.5 * np.cos(np.pi * (np.arange(ramp) + 0.5) / ramp)
        w[:ramp] = r
        w[-ramp:] = r[::-1]
    return w


def _grey_tile(img_rgb: np.ndarray, size: int, rng: np.random.Generator) -> np.ndarray:
    """A random square crop of ``img_rgb``, randomly rotated/flipped, resized to ``size`` px, grey float32."""
    grey = cv2.cvtColor(img_rgb, cv2.COLOR_RGB2GRAY)
    h, w = grey.shape
    side = int(min(h, w) * rng.uniform(0.6, 1.0))
    y, x = int(rng.integers(0, h - side + 1)), int(rng.integers(0, w - side + 1))
    crop = np.rot90(grey[y : y + side, x : x + side], int(rng.integers(0, 4)))
    if rng.uniform() < 0.5:
        crop = crop[:, ::-1]
    interp = cv2.INTER_AREA if side > size else cv2.INTER_CUBIC
    tile = cv2.resize(np.ascontiguousarray(crop), (size, size), interpolation=interp).astype(np.float32)
    # equalise contrast between tiles so no photograph dominates or vanishes
    return (tile - tile.mean()) / max(float(tile.std()), 1.0) * 45.0 + 128.0


def _build_level0(cfg: TextureConfig) -> np.ndarray:
    x0, x1, y0, y1 = cfg.extent_m
    mpp = cfg.metres_per_pixel
    width, height = int(np.ceil((x1 - x0) / mpp)) + 1, int(np.ceil((y1 - y0) / mpp)) + 1
    if width * height > 400e6:
        raise ConfigError(f"a {width} x {height} px texture is too large; raise metres_per_pixel or shrink extent_m")
    rng = np.random.default_rng([cfg.seed, 2020])
    photos = build_source(cfg.photos, min_side=64)
    photo_imgs = [im for im in (photos.load(i) for i in range(len(photos))) if im is not None]
    proc_imgs = [procedural_image(int(s), 512) for s in rng.integers(0, 2**31, cfg.n_procedural)]
    pitch = max(int(round(cfg.tile_m / mpp)), 8)
    ramp = int(round(pitch * cfg.overlap))
    size = pitch + 2 * ramp
    weight_1d = _feather(size, ramp)
    weight = np.outer(weight_1d, weight_1d)
    acc = np.zeros((height + 2 * size, width + 2 * size), np.float32)
    wsum = np.zeros_like(acc)
    # tiles start one tile before the texture so its border is covered with full weight
    for ty in range(-1, height // pitch + 2):
        for tx in range(-1, width // pitch + 2):
            use_photo = photo_imgs and rng.uniform() < cfg.photo_share
            pool = photo_imgs if use_photo else proc_imgs
            tile = _grey_tile(pool[int(rng.integers(0, len(pool)))], size, rng)
            r0, c0 = size + ty * pitch - ramp, size + tx * pitch - ramp
            if r0 < 0 or c0 < 0 or r0 + size > acc.shape[0] or c0 + size > acc.shape[1]:
                continue
            acc[r0 : r0 + size, c0 : c0 + size] += tile * weight
            wsum[r0 : r0 + size, c0 : c0 + size] += weight
    tex = acc[size : size + height, size : size + width] / np.maximum(wsum[size : size + height, size : size + width], 1e-6)
    return np.clip(tex, 0, 255).astype(np.uint8)


@functools.lru_cache(maxsize=2)
def build_texture(cfg: TextureConfig = TextureConfig()) -> GroundTexture:
    """Build (and cache: flights with the same config share it) the ground texture pyramid."""
    level0 = _build_level0(cfg)
    levels = [level0]
    while min(levels[-1].shape) > 256:
        levels.append(cv2.pyrDown(levels[-1]))
    x0, _x1, _y0, y1 = cfg.extent_m
    mpp = cfg.metres_per_pixel
    world_from_texture = np.array([[mpp, 0.0, x0], [0.0, -mpp, y1], [0.0, 0.0, 1.0]])
    log.info("ground texture %d x %d px at %.1f mm/px, %d levels", level0.shape[1], level0.shape[0], mpp * 1e3, len(levels))
    return GroundTexture(levels=levels, world_from_texture=world_from_texture, config=cfg)
