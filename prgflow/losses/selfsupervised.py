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
from prgflow.geometry import get_warp, rescale_normalised
from prgflow.geometry.image_warp import warp_image
from prgflow.losses.photometric import gaussian_kernel1d, separable_filter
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


def range_penalty(h: torch.Tensor, bound: Sequence[float]) -> torch.Tensor:
    """``E sum_j relu(|h_j| - bound_j)``: zero inside the training range ``+-gamma``, linear outside."""
    b = torch.as_tensor(bound, dtype=h.dtype, device=h.device)
    return torch.relu(h[:, : b.numel()].abs() - b).sum(dim=1).mean()


class SelfSupervisedLoss(nn.Module):
    """``sum_k w_k [mean_sigma D(B_sigma W(P1, h_k), B_sigma P2) + lambda_r R_range(h_k)]`` (default: final block only).

    ``distance`` is a :class:`PhotometricLoss` or a shorthand string such as
    ``"SSIM(I) + 0.1*L1(C(I))"``.  ``forward(x, preds)`` takes the network
    input ``x`` ``[B, 2C, 128, 128]`` in [0, 1] and its predictions (one
    ``[B, 3]`` tensor or the list of per-block ones).

    Two optional regularisers (the paper's ``lambda_i R_i``) against what we saw
    go wrong on textured images: the photometric basin of the true warp is only
    a few pixels wide, and a network that starts at the identity can instead
    lower the loss by magnifying ``P1`` into a smooth blob (``|s|`` >> 1).

    * ``blur_sigmas``: the distance is averaged over Gaussian-blurred copies
      (``B_sigma``, sigma in px; 0 = unblurred), which widens the basin;
    * ``range_bound`` / ``range_weight``: :func:`range_penalty` on predictions
      outside the training range (labels never leave ``+-gamma``, so it is zero
      at the truth);
    * ``symmetric``: also compare ``W(P2, h^-1)`` with ``P1``.  Bilinear
      magnification blurs, and a blurred image matches a misaligned texture
      better, which biases the one-way loss towards ``s > 0``; in the backward
      direction the same ``h`` minifies, so the bias cancels.

    Both are off by default (the paper's plain loss).
    """

    def __init__(
        self,
        distance: PhotometricLoss | str,
        block_weights: Sequence[float] | None = None,
        ratio: float = PATCH_RATIO,
        blur_sigmas: Sequence[float] = (0.0,),
        range_bound: Sequence[float] | None = None,
        range_weight: float = 0.0,
        symmetric: bool = False,
    ) -> None:
        super().__init__()
        self.distance = parse_loss(distance) if isinstance(distance, str) else distance
        self.block_weights = block_weights
        self.ratio = ratio
        if not blur_sigmas or any(sg < 0 for sg in blur_sigmas):
            raise InputError(f"blur_sigmas must be a non-empty list of sigmas >= 0, got {blur_sigmas}")
        self.blur_sigmas = tuple(float(sg) for sg in blur_sigmas)
        self.range_bound = None if range_bound is None else tuple(float(v) for v in range_bound)
        self.range_weight = float(range_weight)
        self.symmetric = symmetric

    def photometric(self, p1: torch.Tensor, p2: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        total = p1.new_zeros(())
        h_patch = patch_warp_matrix(h.to(p1.dtype), self.ratio)
        for sigma in self.blur_sigmas:
            a, b = (p1, p2) if sigma == 0 else (_blur(p1, sigma), _blur(p2, sigma))
            warped, valid = warp_image(a, h_patch)
            d = self.distance(warped, b, valid)
            if self.symmetric:  # also P2 warped back by H^-1 against P1: zoom-in and zoom-out biases cancel
                back, valid_back = warp_image(b, torch.linalg.inv(h_patch))
                d = 0.5 * (d + self.distance(back, a, valid_back))
            total = total + d
        return total / len(self.blur_sigmas)

    def forward(self, x: torch.Tensor, preds: torch.Tensor | Sequence[torch.Tensor]) -> torch.Tensor:
        p1, p2 = split_stack(x)
        blocks = [preds] if isinstance(preds, torch.Tensor) else list(preds)
        total = x.new_zeros(())
        for w, h in zip(resolve_block_weights(len(blocks), self.block_weights), blocks):
            if w:
                total = total + w * self.photometric(p1, p2, h)
                if self.range_bound is not None and self.range_weight:
                    total = total + w * self.range_weight * range_penalty(h, self.range_bound)
        return total


def _blur(x: torch.Tensor, sigma: float) -> torch.Tensor:
    return separable_filter(x, gaussian_kernel1d(sigma, int(3.5 * sigma + 0.5), x.dtype), padding="reflect")
