"""Where a stacked block's gradient comes from, path by path (what ``detach_warps`` cuts).

In the inverse-compositional stack (``prgflow.models.stack``) block k's increment dH_k reaches the
loss of every later block j > k along two paths:

- the **composition path**: H_j = dH_j ... dH_k ... dH_1, the warp block j is scored on, holds dH_k;
- the **warp path**: block k+1 sees P1 warped by H_k (and every later block by a warp that holds it),
  so dH_k moves the image the later blocks look at.

The gradient on block k's weights is therefore ``g_own + g_composition + g_warp``, with ``g_own``
from block k's own loss term.  ``TrainConfig.detach_warps`` keeps ``g_own + g_composition`` and
drops ``g_warp``.  ``block_gradients`` measures the three on real batches with
``torch.autograd.grad``: ``g_composition`` is the later terms' gradient with the warps detached,
``g_warp`` what the warps add to it.

The loss is the supervised per-block L2 of training (``prgflow.training.losses_hook``); the model
is evaluated in training mode (batch statistics), on a copy, so the caller's model is untouched.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable
from dataclasses import asdict, dataclass

import torch

from prgflow.table import Col, markdown
from prgflow.training.losses_hook import supervised_block_terms


@dataclass(frozen=True)
class BlockGradients:
    """Gradient norms on one block's weights (L2 over all its parameters) and their agreement."""

    block: int  # 1-based, in stack order
    own: float  # ||g_own||: from the block's own loss term
    composition: float  # ||g_composition||: later terms, through the composed warp
    warp: float  # ||g_warp||: later terms, through the image warps (cut by detach_warps)
    cos_warp_rest: float  # cosine of g_warp with g_own + g_composition (what detach_warps keeps)

    @property
    def warp_share(self) -> float:
        """||g_warp|| against ||g_own|| + ||g_composition|| (above 1: the warp path outweighs the rest)."""
        return self.warp / max(self.own + self.composition, 1e-30)

    def as_dict(self) -> dict:
        return {**asdict(self), "warp_share": self.warp_share}


def _flat(grads: tuple[torch.Tensor | None, ...], params: list[torch.Tensor]) -> torch.Tensor:
    return torch.cat([(g if g is not None else torch.zeros_like(p)).reshape(-1) for g, p in zip(grads, params)])


def _terms(model: torch.nn.Module, x: torch.Tensor, target: torch.Tensor, block_weight: float,
           detach_warps: bool) -> list[torch.Tensor]:
    model.detach_warps = detach_warps
    preds = model(x)
    return supervised_block_terms(preds, target, model.component_masks(), block_weight)


def block_gradient_vectors(
    model: torch.nn.Module, x: torch.Tensor, target: torch.Tensor, block_weight: float = 0.5
) -> list[dict[str, torch.Tensor]]:
    """Per block but the last (which has no later terms): flat ``own``, ``composition``, ``warp`` gradients."""
    work = copy.deepcopy(model).train()
    attached = _terms(work, x, target, block_weight, detach_warps=False)
    detached = _terms(work, x, target, block_weight, detach_warps=True)
    out = []
    for k in range(len(work.blocks) - 1):
        params = [p for p in work.blocks[k].parameters() if p.requires_grad]
        own = _flat(torch.autograd.grad(attached[k], params, retain_graph=True, allow_unused=True), params)
        later_all = _flat(torch.autograd.grad(sum(attached[k + 1:]), params, retain_graph=True, allow_unused=True), params)
        later_kept = _flat(torch.autograd.grad(sum(detached[k + 1:]), params, retain_graph=True, allow_unused=True), params)
        out.append({"own": own, "composition": later_kept, "warp": later_all - later_kept})
    return out


def block_gradients(
    model: torch.nn.Module, batches: Iterable[tuple[torch.Tensor, torch.Tensor]], block_weight: float = 0.5
) -> list[BlockGradients]:
    """Mean over ``batches`` (iterable of ``(x, target)``) of each block's path norms and cosine."""
    sums: list[dict[str, float]] = []
    n = 0
    for x, target in batches:
        for k, g in enumerate(block_gradient_vectors(model, x, target, block_weight)):
            kept = g["own"] + g["composition"]
            row = {
                "own": float(g["own"].norm()),
                "composition": float(g["composition"].norm()),
                "warp": float(g["warp"].norm()),
                "cos_warp_rest": float(torch.nn.functional.cosine_similarity(g["warp"], kept, dim=0, eps=1e-30)),
            }
            if k == len(sums):
                sums.append(dict.fromkeys(row, 0.0))
            for key, v in row.items():
                sums[k][key] += v
        n += 1
    if n == 0:
        raise ValueError("block_gradients needs at least one batch")
    return [BlockGradients(block=k + 1, **{key: v / n for key, v in s.items()}) for k, s in enumerate(sums)]


BLOCK_GRADIENT_COLUMNS = (
    Col("block", "block"), Col("own", "own", ".3g"), Col("composition", "composition", ".3g"),
    Col("warp", "warp (cut by detach_warps)", ".3g"), Col("warp_share", "warp / (own + composition)", ".2f"),
    Col("cos_warp_rest", "cos(warp, kept)", "+.2f"),
)


def format_block_gradients(rows: list[BlockGradients]) -> str:
    return markdown(rows, BLOCK_GRADIENT_COLUMNS)
