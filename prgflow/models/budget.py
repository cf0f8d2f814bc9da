"""Size budgets, parameter and FLOP counts, and the width solver.

The paper constrains model *size*: large <= 8.3 MB, small <= 0.83 MB of
float32 weights.  We read MB as 10^6 bytes (the stricter reading), so large
<= 2,075,000 and small <= 207,500 parameters.  The width solver picks, per
(architecture, size, warp configuration), the largest first-stage width whose
model fits, then widens the FC layer to fill the budget (>= 97 % used).

FLOPs: one multiply-add = 2 FLOPs, counted over convolutions and linear
layers for one pair (batch 1); warping and elementwise ops are left out (they
are < 1 % here).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from prgflow.errors import ConfigError

BYTES_PER_PARAM = 4
SIZE_BUDGET_BYTES = {"large": 8.3e6, "small": 0.83e6}
DEFAULT_HIDDEN = {"large": 128, "small": 32}


def budget_params(size: str) -> int:
    if size not in SIZE_BUDGET_BYTES:
        raise ConfigError(f"size must be 'large' (<= 8.3 MB) or 'small' (<= 0.83 MB), not {size!r}")
    return int(SIZE_BUDGET_BYTES[size] // BYTES_PER_PARAM)


def count_params(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def model_mb(model: nn.Module) -> float:
    return count_params(model) * BYTES_PER_PARAM / 1e6


@torch.no_grad()
def count_flops(model: nn.Module, in_channels: int, size: int = 128) -> float:
    """FLOPs of one forward pass on one pair (2 per multiply-add)."""
    macs = 0

    def conv_hook(mod: nn.Conv2d, _inp, out: torch.Tensor) -> None:
        nonlocal macs
        k = mod.kernel_size[0] * mod.kernel_size[1] * (mod.in_channels // mod.groups)
        macs += out.numel() // out.shape[0] * k

    def linear_hook(mod: nn.Linear, _inp, out: torch.Tensor) -> None:
        nonlocal macs
        macs += mod.in_features * mod.out_features

    handles = []
    for m in model.modules():
        if isinstance(m, nn.Conv2d):
            handles.append(m.register_forward_hook(conv_hook))
        elif isinstance(m, nn.Linear):
            handles.append(m.register_forward_hook(linear_hook))
    was_training = model.training
    model.eval()
    try:
        model(torch.rand(1, 2 * in_channels, size, size))
    finally:
        model.train(was_training)
        for h in handles:
            h.remove()
    return 2.0 * macs


@dataclass(frozen=True)
class Widths:
    width: int
    hidden: int


def solve_widths(build, size: str, min_width: int = 2, max_width: int = 256, multiple: int = 1,
                 fit_hidden: int | None = None) -> Widths:
    """Largest ``width`` with ``build(width, fit_hidden)`` under budget, then fill with ``hidden``.

    ``build(width, hidden) -> nn.Module``; parameter count must grow with both.
    ``multiple``: only widths that are multiples of it (channel counts that fill
    the CPU's vector registers); ``fit_hidden`` (default: the size's default
    hidden width) is the FC width the candidate widths must fit with.
    """
    limit = budget_params(size)
    h0 = DEFAULT_HIDDEN[size] if fit_hidden is None else fit_hidden
    lo, hi = -(-min_width // multiple), max_width // multiple  # in units of ``multiple``
    if lo > hi or count_params(build(lo * multiple, h0)) > limit:
        raise ConfigError(f"even width {lo * multiple} exceeds the {size} budget of {limit} parameters")
    while lo < hi:  # binary search the largest width that fits
        mid = (lo + hi + 1) // 2
        if count_params(build(mid * multiple, h0)) <= limit:
            lo = mid
        else:
            hi = mid - 1
    width = lo * multiple
    p0, p1 = count_params(build(width, h0)), count_params(build(width, h0 + 1))
    per_hidden = p1 - p0
    hidden = h0 + max(0, (limit - p0) // per_hidden) if per_hidden > 0 else h0
    while count_params(build(width, hidden)) > limit:  # guard against rounding
        hidden -= 1
    return Widths(width, hidden)
