"""Exponential moving average of a model's weights (Polyak averaging).

``theta_ema <- d * theta_ema + (1 - d) * theta`` after every optimiser step, with
the decay warmed up as ``d_t = min(d, (1 + t) / (10 + t))`` so that the average
does not remember the first steps for thousands of steps (the warm-up used by
TensorFlow's ``ExponentialMovingAverage(num_updates=...)`` and timm's
``ModelEmaV2``).  Buffers (BatchNorm running statistics) are copied, not
averaged: they are statistics of the live weights' activations.  Validation and
``best.safetensors`` use the averaged weights when ``ema_decay`` > 0.
"""

from __future__ import annotations

import copy

import torch


class WeightAverage:
    """The averaged copy of ``model``; ``update(model, step)`` after each optimiser step."""

    def __init__(self, model: torch.nn.Module, decay: float) -> None:
        if not 0.0 < decay < 1.0:
            raise ValueError(f"ema_decay must lie in (0, 1), not {decay}")
        self.decay = decay
        self.model = copy.deepcopy(model).eval()
        for p in self.model.parameters():
            p.requires_grad_(False)

    def decay_at(self, step: int) -> float:
        return min(self.decay, (1.0 + step) / (10.0 + step))

    @torch.no_grad()
    def update(self, model: torch.nn.Module, step: int) -> None:
        d = self.decay_at(step)
        for avg, live in zip(self.model.parameters(), model.parameters()):
            avg.lerp_(live.detach(), 1.0 - d)
        for avg, live in zip(self.model.buffers(), model.buffers()):
            avg.copy_(live)
