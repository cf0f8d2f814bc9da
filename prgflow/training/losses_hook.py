"""The supervised loss of the paper (Eq. L2) over every block's prediction.

``L = sum_k w_k * mean_batch sum_j c_j (m_kj * (h_kj - h_j))^2`` with ``w_K = 1``
for the last block and ``block_loss_weight`` for the others; ``m_k`` masks the
components that blocks ``1..k`` have determined (a translation block is not
asked for scale); ``c`` are the per-component weights (``component_loss_weights``,
all 1 by default: the paper's plain L2).  Other losses (self-supervised, distillation) plug in through
``prgflow.losses`` when that package provides ``build_training_loss``.
"""

from __future__ import annotations

import torch


def supervised_block_terms(
    preds: list[torch.Tensor], target: torch.Tensor, masks: list[torch.Tensor], block_weight: float,
    component_weights: list[float] | tuple[float, ...] = (),
) -> list[torch.Tensor]:
    """The loss's weighted terms ``w_k * mean_batch sum_j c_j (m_kj (h_kj - h_j))^2``, one per block, in stack order."""
    n = target.shape[1]
    c = torch.ones(n, dtype=target.dtype, device=target.device)
    if len(component_weights):
        if len(component_weights) != n:
            raise ValueError(f"component_loss_weights has {len(component_weights)} weights; the labels have "
                             f"{n} components ([s, tx, ty] or [s, tx, ty, yaw])")
        c = torch.as_tensor(component_weights, dtype=target.dtype, device=target.device)
    last = len(preds) - 1
    terms = []
    for k, (pred, mask) in enumerate(zip(preds, masks)):
        w = 1.0 if k == last else block_weight
        diff = (pred[:, :n] - target) * mask[:n].to(target.device)
        terms.append(w * (c * diff * diff).sum(dim=1).mean())
    return terms


def supervised_block_loss(
    preds: list[torch.Tensor], target: torch.Tensor, masks: list[torch.Tensor], block_weight: float,
    component_weights: list[float] | tuple[float, ...] = (),
) -> torch.Tensor:
    total = torch.zeros((), dtype=target.dtype, device=target.device)
    for term in supervised_block_terms(preds, target, masks, block_weight, component_weights):
        total = total + term
    return total
