"""The paper's supervised loss (Eq. L2) over the list of block predictions.

    L_s = E(|| h_pred - h_true ||_2)                                   (paper Eq. 4)

The norm is the plain Euclidean norm of ``[s, tx, ty]`` (not squared, as the
paper writes it; ``squared=True`` gives the usual MSE-style variant).  An
IC-STN stack returns one *composed* prediction per block (RAFT-style
``sequence_loss``); ``block_weights`` weights them.  The default puts all the
weight on the final block: the composed prediction after a translation-only
block carries no scale, so a loss on it could never reach zero.
"""

from __future__ import annotations

from typing import Sequence

import torch

from prgflow.errors import InputError


def l2_norm_loss(pred: torch.Tensor, target: torch.Tensor, squared: bool = False, eps: float = 1e-12) -> torch.Tensor:
    """``E ||pred - target||_2`` over the batch; ``[B, 3]`` each (eps keeps the gradient finite at 0)."""
    if pred.shape != target.shape or pred.ndim != 2:
        raise InputError(f"predictions {tuple(pred.shape)} and labels {tuple(target.shape)} must both be [B, n]")
    sq = ((pred - target) ** 2).sum(dim=1)
    return sq.mean() if squared else torch.sqrt(sq + eps).mean()


def _as_list(preds: torch.Tensor | Sequence[torch.Tensor]) -> list[torch.Tensor]:
    if isinstance(preds, torch.Tensor):
        return [preds]
    out = list(preds)
    if not out:
        raise InputError("no block predictions given")
    return out


def resolve_block_weights(n_blocks: int, block_weights: Sequence[float] | None) -> list[float]:
    """Default: ``[0, ..., 0, 1]`` (final block only)."""
    if block_weights is None:
        return [0.0] * (n_blocks - 1) + [1.0]
    w = [float(x) for x in block_weights]
    if len(w) != n_blocks:
        raise InputError(f"{len(w)} block weights for {n_blocks} block predictions")
    return w


def supervised_loss(
    preds: torch.Tensor | Sequence[torch.Tensor],
    target: torch.Tensor,
    block_weights: Sequence[float] | None = None,
    squared: bool = False,
) -> torch.Tensor:
    """``sum_k w_k L_s(h_k, h_true)`` over the blocks' composed predictions ``h_k`` ``[B, 3]``."""
    blocks = _as_list(preds)
    weights = resolve_block_weights(len(blocks), block_weights)
    total = target.new_zeros(())
    for w, h in zip(weights, blocks):
        if w:
            total = total + w * l2_norm_loss(h, target, squared)
    return total
