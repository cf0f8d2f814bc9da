"""The supervised loss of the paper (Eq. L2) over every block's prediction.

``L = sum_k w_k * mean_batch || m_k * (h_k - h) ||^2`` with ``w_K = 1`` for the
last block and ``block_loss_weight`` for the others; ``m_k`` masks the
components that blocks ``1..k`` have determined (a translation block is not
asked for scale).  Other losses (self-supervised, distillation) plug in through
``prgflow.losses`` when that package provides ``build_training_loss``.
"""

from __future__ import annotations

import torch


def supervised_block_terms(
    preds: list[torch.Tensor], target: torch.Tensor, masks: list[torch.Tensor], block_weight: float
) -> list[torch.Tensor]:
    """The loss's weighted terms ``w_k * mean_batch || m_k * (h_k - h) ||^2``, one per block, in stack order."""
    last = len(preds) - 1
    terms = []
    for k, (pred, mask) in enumerate(zip(preds, masks)):
        w = 1.0 if k == last else block_weight
        diff = (pred[:, : target.shape[1]] - target) * mask[: target.shape[1]].to(target.device)
        terms.append(w * (diff * diff).sum(dim=1).mean())
    return terms


def supervised_block_loss(
    preds: list[torch.Tensor], target: torch.Tensor, masks: list[torch.Tensor], block_weight: float
) -> torch.Tensor:
    total = torch.zeros((), dtype=target.dtype, device=target.device)
    for term in supervised_block_terms(preds, target, masks, block_weight):
        total = total + term
    return total
