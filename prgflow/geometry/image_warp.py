"""Differentiable batched image warp (PyTorch).

Convention: see :mod:`prgflow.geometry.warps`.  ``warp_image(img, H)`` renders
the image that a camera sees after the content moved by ``H``: output pixel at
normalised ``x`` samples ``img`` at ``H^-1 x`` (bilinear, zeros outside,
``align_corners=False`` as in :mod:`prgflow.geometry.coords`).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from prgflow.errors import InputError


def _base_grid(height: int, width: int, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    # pixel centres in normalised coordinates, align_corners=False
    u = (torch.arange(width, dtype=dtype, device=device) * 2 + 1) / width - 1
    v = (torch.arange(height, dtype=dtype, device=device) * 2 + 1) / height - 1
    vv, uu = torch.meshgrid(v, u, indexing="ij")
    return torch.stack([uu, vv, torch.ones_like(uu)], dim=-1)  # [H, W, 3]


def invert_affine(mat: torch.Tensor) -> torch.Tensor:
    """Closed-form inverse of ``[B, 3, 3]`` affine warps (last row 0, 0, 1).

    Export-friendly (ONNX has no matrix inverse): ``[A t; 0 1]^-1 = [A^-1, -A^-1 t; 0 1]``.
    """
    a, b, c, d = mat[:, 0, 0], mat[:, 0, 1], mat[:, 1, 0], mat[:, 1, 1]
    det = a * d - b * c
    i00, i01, i10, i11 = d / det, -b / det, -c / det, a / det
    tx, ty = mat[:, 0, 2], mat[:, 1, 2]
    row0 = torch.stack([i00, i01, -(i00 * tx + i01 * ty)], dim=-1)
    row1 = torch.stack([i10, i11, -(i10 * tx + i11 * ty)], dim=-1)
    row2 = torch.zeros_like(row0)
    row2[:, 2] = 1
    return torch.stack([row0, row1, row2], dim=1)


def sample_grid(
    dst_norm_trans_src_norm: torch.Tensor, height: int, width: int, affine: bool = False
) -> torch.Tensor:
    """The ``grid_sample`` grid for a batch of warps ``[B, 3, 3]``: ``H^-1 x``.

    ``affine=True`` promises the warps are affine and uses the closed-form inverse.
    """
    if dst_norm_trans_src_norm.ndim != 3 or tuple(dst_norm_trans_src_norm.shape[1:]) != (3, 3):
        raise InputError(f"expected warps of shape [B, 3, 3], got {tuple(dst_norm_trans_src_norm.shape)}")
    if affine:
        inv = invert_affine(dst_norm_trans_src_norm)
        base = _base_grid(height, width, inv.dtype, inv.device)
        return torch.einsum("bij,hwj->bhwi", inv[:, :2], base)
    inv = torch.linalg.inv(dst_norm_trans_src_norm)
    base = _base_grid(height, width, inv.dtype, inv.device)  # [H, W, 3]
    src = torch.einsum("bij,hwj->bhwi", inv, base)
    return src[..., :2] / src[..., 2:3]


def warp_image(
    image: torch.Tensor, dst_norm_trans_src_norm: torch.Tensor, mode: str = "bilinear", affine: bool = False
) -> tuple[torch.Tensor, torch.Tensor]:
    """Warp ``[B, C, H, W]`` images by ``[B, 3, 3]`` normalised warps.

    Returns ``(warped, valid)``; ``valid`` is ``[B, 1, H, W]``, 1 where the sample
    location fell inside the source image (used to mask photometric losses).
    """
    if image.ndim != 4:
        raise InputError(f"expected images of shape [B, C, H, W], got {tuple(image.shape)}")
    b, _, h, w = image.shape
    if dst_norm_trans_src_norm.shape[0] != b:
        raise InputError(f"{b} images but {dst_norm_trans_src_norm.shape[0]} warps")
    grid = sample_grid(dst_norm_trans_src_norm.to(image.dtype), h, w, affine=affine)
    warped = F.grid_sample(image, grid, mode=mode, padding_mode="zeros", align_corners=False)
    inside = (grid.abs() <= 1).all(dim=-1, keepdim=True).permute(0, 3, 1, 2).to(image.dtype)
    return warped, inside
