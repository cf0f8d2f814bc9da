"""A PX4Flow-style block matcher: SAD over a small binned image, translation only.

After Honegger, Meier, Tanskanen, Pollefeys, "An open source and open hardware
embedded metric optical flow CMOS camera for indoor and outdoor applications",
ICRA 2013, Sec. III-A: the image is binned to 64 x 64 px, a grid of 8 x 8 px
blocks is matched by the sum of absolute differences (SAD) over a small search
window, blocks without texture are skipped, and the flow is the mean of the
block flows.  Differences, on purpose: the search radius is larger (the board
matches at 250-400 Hz, our pipeline every 4 frames at 90 Hz), the sub-pixel
step is a parabola through the SAD minimum and its neighbours (the board tests
half-pixel offsets), and the block flows are combined by their median (robust
where the board uses a histogram).

Convention: same as :mod:`prgflow.baselines.base`: ``estimate(p1, p2)`` on two
128 x 128 patches returns ``[0, tx, ty]`` (``s`` is never estimated) in label
units, ``150 * t`` patch pixels; ``[nan, nan, nan]`` when too few blocks match.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from prgflow.baselines.base import NAN3, as_grey_patch
from prgflow.odometry.derotate import LABEL_PX


@dataclass(frozen=True)
class PX4FlowConfig:
    binning: int = 2  # 128 px patch -> 64 x 64, the board's image size
    tile: int = 8  # block side (board: 8)
    blocks: int = 5  # blocks per side (board: 5 x 5)
    radius: int = 16  # search radius in binned px (board: 4): 32 patch px, the fastest simulated motion is ~30
    min_texture: float = 2.0  # mean |gradient| of a block (grey levels) below which it is skipped
    min_blocks: int = 3


class PX4FlowMatcher:
    """SAD block matching; see the module docstring."""

    name = "px4flow"

    def __init__(self, config: PX4FlowConfig = PX4FlowConfig()) -> None:
        self.config = config

    def _binned(self, patch: np.ndarray, which: str) -> np.ndarray:
        g = as_grey_patch(patch, which)
        b = self.config.binning
        h, w = g.shape[0] // b * b, g.shape[1] // b * b
        return cv2.resize(g[:h, :w], (w // b, h // b), interpolation=cv2.INTER_AREA).astype(np.int16)

    def estimate(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        c = self.config
        a, b = self._binned(p1, "p1"), self._binned(p2, "p2")
        n = a.shape[0]
        lo, hi = c.radius, n - c.radius - c.tile
        if hi < lo:
            return NAN3.copy()
        origins = np.linspace(lo, hi, c.blocks).round().astype(int)
        flows = []
        for y0 in origins:
            for x0 in origins:
                tile = a[y0 : y0 + c.tile, x0 : x0 + c.tile]
                texture = 0.5 * (np.abs(np.diff(tile, axis=0)).mean() + np.abs(np.diff(tile, axis=1)).mean())
                if texture < c.min_texture:
                    continue
                region = b[y0 - c.radius : y0 + c.radius + c.tile, x0 - c.radius : x0 + c.radius + c.tile]
                windows = sliding_window_view(region, (c.tile, c.tile))  # [2r+1, 2r+1, tile, tile]
                sad = np.abs(windows - tile).sum(axis=(-1, -2)).astype(np.float64)
                iy, ix = np.unravel_index(int(np.argmin(sad)), sad.shape)
                if iy in (0, 2 * c.radius) or ix in (0, 2 * c.radius):
                    continue  # minimum on the border of the search window: motion out of range
                dy = _parabola(sad[iy - 1, ix], sad[iy, ix], sad[iy + 1, ix])
                dx = _parabola(sad[iy, ix - 1], sad[iy, ix], sad[iy, ix + 1])
                flows.append((ix - c.radius + dx, iy - c.radius + dy))
        if len(flows) < c.min_blocks:
            return NAN3.copy()
        fx, fy = np.median(np.asarray(flows), axis=0)
        px = c.binning / LABEL_PX  # binned px -> label units
        return np.array([0.0, fx * px, fy * px])


def _parabola(left: float, centre: float, right: float) -> float:
    """Sub-pixel offset of the vertex of the parabola through three samples (in [-0.5, 0.5])."""
    den = left - 2 * centre + right
    return float(np.clip(0.5 * (left - right) / den, -0.5, 0.5)) if den > 0 else 0.0
