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

from prgflow.geometry.warps import Array, _ops, as_array, is_tensor


def pixel_from_normalised_matrix(width: int, height: int, like: Array | None = None) -> Array:
    """3x3 ``T`` with ``[x, y, 1] = T @ [u, v, 1]`` for a ``width x height`` image (float64 NumPy, or as ``like``)."""
    ref = as_array(0.0) if like is None else like
    return _ops(ref).const([[width / 2, 0, width / 2 - 0.5], [0, height / 2, height / 2 - 0.5], [0, 0, 1]], ref)


def normalised_to_pixel(points: Array, width: int, height: int) -> Array:
    """``[..., 2]`` normalised ``(u, v)`` -> pixel ``(x, y)``."""
    p = as_array(points)
    return _ops(p).stack([(p[..., 0] + 1) * width / 2 - 0.5, (p[..., 1] + 1) * height / 2 - 0.5])


def pixel_to_normalised(points: Array, width: int, height: int) -> Array:
    """``[..., 2]`` pixel ``(x, y)`` -> normalised ``(u, v)``."""
    p = as_array(points)
    return _ops(p).stack([(2 * p[..., 0] + 1) / width - 1, (2 * p[..., 1] + 1) / height - 1])


def warp_normalised_to_pixel(mat: Array, width: int, height: int) -> Array:
    """A normalised-coordinate warp as a pixel-coordinate one: ``T H T^-1``."""
    m = as_array(mat)
    t = pixel_from_normalised_matrix(width, height, like=m)
    return t @ m @ _ops(m).inv(t)


def warp_pixel_to_normalised(mat: Array, width: int, height: int) -> Array:
    """A pixel-coordinate warp as a normalised one: ``T^-1 H T``."""
    m = as_array(mat)
    t = pixel_from_normalised_matrix(width, height, like=m)
    return _ops(m).inv(t) @ m @ t


def apply_homogeneous(mat: Array, points: Array) -> Array:
    """Apply ``[..., 3, 3]`` warps to ``[..., N, 2]`` points (with division)."""
    m = as_array(mat)
    p = as_array(points)
    if is_tensor(m):  # the points follow the warps' kind, dtype and device
        p = p.to(m.dtype) if is_tensor(p) else _ops(m).const(p.tolist(), m)
    else:
        p = (p.detach().cpu().numpy() if is_tensor(p) else p).astype(m.dtype)
    ph = _ops(m).cat([p, 0 * p[..., :1] + 1])
    q = ph @ m.swapaxes(-1, -2)
    return q[..., :2] / q[..., 2:3]


__all__ = [
    "apply_homogeneous",
    "normalised_to_pixel",
    "pixel_from_normalised_matrix",
    "pixel_to_normalised",
    "warp_normalised_to_pixel",
    "warp_pixel_to_normalised",
]
