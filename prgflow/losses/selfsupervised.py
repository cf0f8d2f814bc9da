"""Self-supervised loss: warp P1 by the predicted h and compare it with P2.

    L_us = E(D(W(P1, h_pred), P2) + lambda_i R_i)                     (paper Eq. 5)

Convention: the label ``h = [s, tx, ty]`` lives in the normalised coordinates
of the 300 x 300 crop (:mod:`prgflow.data.pairs`), while ``P1`` and ``P2`` are
its centre 128 x 128 patches.  With crop coordinates ``c = r p`` of patch
coordinates ``p`` (``r = 128 / 300``), the warp in patch coordinates is
``S^-1 H(h) S`` (:func:`prgflow.geometry.rescale_normalised`): the zoom is
unchanged and the translation is divided by ``r``.  ``W(P1, h)`` is
:func:`prgflow.geometry.warp_image` (``W(P1)(x) = P1(H^-1 x)``, so with the
true ``h`` it reproduces ``P2``); pixels that sampled outside ``P1`` are
masked out of the distance.
"""

from __future__ import annotations

from typing import Sequence

import torch
from torch import nn

from prgflow.data.pairs import PATCH_RATIO
from prgflow.errors import InputError
from prgflow.geometry import get_warp, rescale_normalised, warp_image
from prgflow.losses.shorthand import PhotometricLoss, parse_loss
from prgflow.losses.supervised import resolve_block_weights


def patch_warp_matrix(h_crop: torch.Tensor, ratio: float = PATCH_RATIO) -> torch.Tensor:
    """``[B, 3]`` crop-normalised ``h`` -> ``[B, 3, 3]`` warp in patch-normalised coordinates."""
    if h_crop.ndim != 2 or h_crop.shape[1] != 3:
        raise InputError(f"expected h of shape [B, 3] (s, tx, ty), got {tuple(h_crop.shape)}")
    return rescale_normalised(get_warp("pseudo_similarity").to_matrix(h_crop), ratio)


def warp_patch(p1: torch.Tensor, h_crop: torch.Tensor, ratio: float = PATCH_RATIO) -> tuple[torch.Tensor, torch.Tensor]:
    """``W(P1, h)``: ``(warped [B, C, H, W], valid [B, 1, H, W])``."""
    return warp_image(p1, patch_warp_matrix(h_crop.to(p1.dtype), ratio))


def split_stack(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Network input ``[B, 2C, H, W]`` (P1 channels, then P2) -> ``(P1, P2)``."""
    if x.ndim != 4 or x.shape[1] % 2:
        raise InputError(f"expected a stacked pair [B, 2C, H, W], got {tuple(x.shape)}")
    c = x.shape[1] // 2
    return x[:, :c], x[:, c:]


class SelfSupervisedLoss(nn.Module):
    """``sum_k w_k D(W(P1, h_k), P2)`` over the block predictions ``h_k`` (default: final only).

    ``distance`` is a :class:`PhotometricLoss` or a shorthand string such as
    ``"SSIM(I) + 0.1*L1(C(I))"``.  ``forward(x, preds)`` takes the network
    input ``x`` ``[B, 2C, 128, 128]`` in [0, 1] and its predictions (one
    ``[B, 3]`` tensor or the list of per-block ones).
    """

    def __init__(self, distance: PhotometricLoss | str, block_weights: Sequence[float] | None = None, ratio: float = PATCH_RATIO) -> None:
        super().__init__()
        self.distance = parse_loss(distance) if isinstance(distance, str) else distance
        self.block_weights = block_weights
        self.ratio = ratio

    def forward(self, x: torch.Tensor, preds: torch.Tensor | Sequence[torch.Tensor]) -> torch.Tensor:
        p1, p2 = split_stack(x)
        blocks = [preds] if isinstance(preds, torch.Tensor) else list(preds)
        total = x.new_zeros(())
        for w, h in zip(resolve_block_weights(len(blocks), self.block_weights), blocks):
            if w:
                warped, valid = warp_patch(p1, h, self.ratio)
                total = total + w * self.distance(warped, p2, valid)
        return total
