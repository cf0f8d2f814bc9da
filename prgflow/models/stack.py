"""PRGFlowNet: warp blocks stacked inverse-compositionally (IC-STN).

Forward, as in the paper (Sec. II, after IC-STN):

    H_0 = I
    for block k:   x_k = [ W(P1, H_{k-1}),  P2 ]      (IC: always resample the original P1)
                   dH_k = M(block_k(x_k))             (increment of the block's family)
                   H_k  = dH_k @ H_{k-1}              (normalised by H[2, 2])

and every ``H_k`` is returned as a vector, for per-block losses.  The variant
``inverse_compositional=False`` is the authors' public code: every block sees
the raw stack ``[P1, P2]`` and only the outputs are composed.

With ``resolution=64`` (the ``-half`` variant) the pair is first averaged
over 2 x 2 pixel boxes, and the blocks and the warps work on the 64 px
patches; warps live in normalised coordinates, so nothing else changes.

Convention: the input is ``[B, 2C, 128, 128]`` float in [0, 1], P1's channels
first.  Predictions are ``[s, tx, ty]`` (``[s, tx, ty, yaw]`` with a Y block) in
the normalised coordinates of the 300 px crop (prgflow.data.pairs); to warp
the 128 px patch, the translation is divided by ``crop_ratio`` = 128/300
(prgflow.geometry.warps.rescale_normalised).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from prgflow.geometry.image_warp import warp_image
from prgflow.models.warpconfig import BLOCK_KINDS


class PRGFlowNet(nn.Module):
    def __init__(
        self,
        blocks: list[nn.Module],
        kinds: tuple[str, ...],
        in_channels: int,
        inverse_compositional: bool = True,
        crop_ratio: float = 128 / 300,
        resolution: int = 128,
    ) -> None:
        super().__init__()
        self.blocks = nn.ModuleList(blocks)
        self.kinds = tuple(kinds)
        self.in_channels = in_channels
        self.inverse_compositional = inverse_compositional
        self.crop_ratio = crop_ratio
        if resolution <= 0 or 128 % resolution:
            raise ValueError(f"the working resolution must divide the 128 px patch, got {resolution}")
        self.resolution = int(resolution)
        self.with_yaw = "Y" in kinds
        self.n_out = 4 if self.with_yaw else 3
        # training only: warp each block's input with the composed warp detached from the graph, so
        # a block's weights get no gradient from the later blocks' losses through the image warp
        # (IC-STN back-propagates through it; a thin SqueezeNet stack diverges that way here)
        self.detach_warps = False

    def _vector(self, h: torch.Tensor) -> torch.Tensor:
        # least-squares projection onto the (pseudo-)similarity (prgflow.geometry.warps)
        a = 0.5 * (h[:, 0, 0] + h[:, 1, 1])
        if not self.with_yaw:
            return torch.stack([a - 1, h[:, 0, 2], h[:, 1, 2]], dim=-1)
        b = 0.5 * (h[:, 1, 0] - h[:, 0, 1])
        return torch.stack([torch.sqrt(a * a + b * b) - 1, h[:, 0, 2], h[:, 1, 2], torch.atan2(b, a)], dim=-1)

    def _patch_warp(self, h: torch.Tensor) -> torch.Tensor:
        # S^-1 H S with S = diag(r, r, 1): translation / r (affine warps only)
        scale = torch.tensor([1.0, 1.0, 1.0 / self.crop_ratio], dtype=h.dtype, device=h.device)
        top = h[:, :2, :] * scale
        return torch.cat([top, h[:, 2:, :]], dim=1)

    def _standardise(self, x: torch.Tensor) -> torch.Tensor:
        # each patch to zero mean, unit variance (over its pixels and channels): the
        # blocks become blind to brightness/contrast offsets between P1 and P2 (an
        # addition to the paper, which fed raw intensities)
        c = self.in_channels
        b = x.shape[0]
        parts = x.reshape(b, 2, c, *x.shape[2:])
        mean = parts.mean(dim=(2, 3, 4), keepdim=True)
        std = parts.std(dim=(2, 3, 4), keepdim=True)
        return ((parts - mean) / (std + 1e-3)).reshape_as(x)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        c = self.in_channels
        if x.shape[-1] != self.resolution:
            x = F.avg_pool2d(x, x.shape[-1] // self.resolution)
        p1, p2 = x[:, :c], x[:, c:]
        h = torch.eye(3, dtype=x.dtype, device=x.device).expand(x.shape[0], 3, 3)
        preds = []
        for k, (kind, block) in enumerate(zip(self.kinds, self.blocks)):
            if self.inverse_compositional and k > 0:
                h_in = h.detach() if self.detach_warps and self.training else h
                p1_warped, _ = warp_image(p1, self._patch_warp(h_in), affine=True)
                inp = torch.cat([p1_warped, p2], dim=1)
            else:
                inp = x
            increment = BLOCK_KINDS[kind].increment_matrix(block(self._standardise(inp)))
            h = increment @ h  # dH @ H (affine: H[2, 2] stays 1)
            preds.append(self._vector(h))
        return preds

    def component_masks(self) -> list[torch.Tensor]:
        """Per block, which output components the blocks so far have determined (for losses)."""
        seen: set[int] = set()
        masks = []
        for kind in self.kinds:
            seen |= set(BLOCK_KINDS[kind].components)
            masks.append(torch.tensor([float(i in seen) for i in range(self.n_out)]))
        return masks
