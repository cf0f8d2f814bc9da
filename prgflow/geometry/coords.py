"""Normalised [-1, 1] <-> pixel coordinates for any W x H image.

Convention:
    Pixel coordinates ``(x, y)`` put the *centre* of the top-left pixel at
    ``(0, 0)``; ``x`` grows to the right (columns), ``y`` downwards (rows).
    Normalised coordinates ``(u, v)`` put the image's outer *edges* at -1 and +1
    (PyTorch ``grid_sample(..., align_corners=False)``)::

        x = (u + 1) * W / 2 - 0.5          u = (2 x + 1) / W - 1

    so one normalised unit is ``W / 2`` pixels (150 px for the 300 px crop, 64 px
    for the 128 px patch).  (The authors' TensorFlow code uses the pixel-centre
    variant, ``(W - 1) / 2`` px per unit; the difference is 0.3 %.)
"""

from __future__ import annotations

import torch

from prgflow.geometry.warps import Array, _as_torch, _back


def pixel_from_normalised_matrix(width: int, height: int, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """3x3 ``T`` with ``[x, y, 1] = T @ [u, v, 1]`` for a ``width x height`` image."""
    return torch.tensor(
        [[width / 2, 0, width / 2 - 0.5], [0, height / 2, height / 2 - 0.5], [0, 0, 1]], dtype=dtype
    )


def normalised_to_pixel(points: Array, width: int, height: int) -> Array:
    """``[..., 2]`` normalised ``(u, v)`` -> pixel ``(x, y)``."""
    p, was_np = _as_torch(points)
    out = torch.stack([(p[..., 0] + 1) * width / 2 - 0.5, (p[..., 1] + 1) * height / 2 - 0.5], dim=-1)
    return _back(out, was_np)


def pixel_to_normalised(points: Array, width: int, height: int) -> Array:
    """``[..., 2]`` pixel ``(x, y)`` -> normalised ``(u, v)``."""
    p, was_np = _as_torch(points)
    out = torch.stack([(2 * p[..., 0] + 1) / width - 1, (2 * p[..., 1] + 1) / height - 1], dim=-1)
    return _back(out, was_np)


def warp_normalised_to_pixel(mat: Array, width: int, height: int) -> Array:
    """A normalised-coordinate warp as a pixel-coordinate one: ``T H T^-1``."""
    m, was_np = _as_torch(mat)
    t = pixel_from_normalised_matrix(width, height, dtype=m.dtype).to(m.device)
    return _back(t @ m @ torch.linalg.inv(t), was_np)


def warp_pixel_to_normalised(mat: Array, width: int, height: int) -> Array:
    """A pixel-coordinate warp as a normalised one: ``T^-1 H T``."""
    m, was_np = _as_torch(mat)
    t = pixel_from_normalised_matrix(width, height, dtype=m.dtype).to(m.device)
    return _back(torch.linalg.inv(t) @ m @ t, was_np)


def apply_homogeneous(mat: Array, points: Array) -> Array:
    """Apply ``[..., 3, 3]`` warps to ``[..., N, 2]`` points (with division)."""
    m, was_np = _as_torch(mat)
    p, _ = _as_torch(points)
    p = p.to(m.dtype)
    ph = torch.cat([p, torch.ones_like(p[..., :1])], dim=-1)
    q = ph @ m.transpose(-1, -2)
    return _back(q[..., :2] / q[..., 2:3], was_np)


__all__ = [
    "apply_homogeneous",
    "normalised_to_pixel",
    "pixel_from_normalised_matrix",
    "pixel_to_normalised",
    "warp_normalised_to_pixel",
    "warp_pixel_to_normalised",
]
