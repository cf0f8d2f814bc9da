"""The deploy view of a network (module, name, channels, training range), random-weight networks for speed, and
the wrapper that keeps only the last block's prediction.

Names are resolved one level up, by :func:`prgflow.estimators.deploy_model.load_model`. Random networks have
their zero-initialised last layers (IC-STN identity start) re-drawn from a seeded normal so that the warps between
blocks are not the identity, which keeps parity checks and quantisation ranges honest.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn



@dataclass
class LoadedModel:
    module: nn.Module  # forward(x [B, 2C, 128, 128] in [0, 1]) -> list of [B, 3]
    name: str
    in_channels: int
    pretrained: bool
    gamma: str | tuple[float, float, float] = "gamma1"  # the warp range it was trained on (prgflow.data.pairs.GAMMAS): int8 calibrates there

    def file_stem(self) -> str:
        """``NAME.WEIGHTS``: the name and the first 10 hex digits of the sha256 of its parameters and buffers, so
        that a folder of exported graphs (``--workdir``) never serves one network's graph for another of the same
        name (random weights against the shipped ones, or two checkpoints)."""
        import hashlib

        digest = hashlib.sha256()
        for key, value in sorted(self.module.state_dict().items()):
            digest.update(key.encode())
            digest.update(value.detach().cpu().contiguous().numpy().tobytes())
        return f"{self.name}.{digest.hexdigest()[:10]}"


def randomize_zero_layers(model: nn.Module, seed: int = 0, std: float = 1e-3) -> nn.Module:
    """Re-draw parameters that are exactly zero (the identity-start heads) from N(0, std)."""
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in model.parameters():
            if p.numel() and not p.any():
                p.copy_(torch.randn(p.shape, generator=gen) * std)
    return model


def random_model(arch: str, size: str, warps: str, seed: int = 0, resolution: int = 128) -> LoadedModel:
    from prgflow.models import create_model

    with torch.random.fork_rng():  # the same random weights in every process, global RNG untouched
        torch.manual_seed(seed)
        model = randomize_zero_layers(create_model(arch, size, warps, resolution=resolution), seed).eval()
    spec = getattr(model, "spec", None)
    name = spec.name if spec is not None else f"{arch}-{warps}-{size}"
    return LoadedModel(model, name, int(getattr(model, "in_channels", 1)), pretrained=False)


class FinalPrediction(nn.Module):
    """Wrap a PRGFlow network so that it returns only the last block's ``[B, 3]`` (what deployment needs)."""

    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)[-1]
