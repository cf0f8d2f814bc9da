"""Turn a MODEL argument into a network: pretrained name, checkpoint path, or ``ARCH:SIZE:WARPS``.

A shipped model's name (``resnet4-t2s2-large``) loads its trained weights, even
though an architecture of the same name is registered.  ``ARCH:SIZE:WARPS``
(e.g. ``resnet:small:Tx2,Sx2``; ``ARCH:SIZE:WARPS:half`` for the 64 px variant)
and architecture names that no shipped model has (``squeezenet4-t2s2-small``,
``vanilla1-ps1-small-half``) give *random* weights: fine for
speed, meaningless for accuracy.  Their zero-initialised last layers (IC-STN identity start) are
re-drawn from a seeded normal so that the warps between blocks are not the
identity, which keeps parity checks and quantisation ranges honest.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
from torch import nn

from prgflow.errors import ConfigError, DeployError, PRGFlowError


@dataclass
class LoadedModel:
    module: nn.Module  # forward(x [B, 2C, 128, 128] in [0, 1]) -> list of [B, 3]
    name: str
    in_channels: int
    pretrained: bool
    gamma: str | tuple[float, float, float] = "gamma1"  # the warp range it was trained on (prgflow.data.pairs.GAMMAS): int8 calibrates there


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


def load_model(spec: str, seed: int = 0) -> LoadedModel:
    """Resolve ``spec`` (see module docstring)."""
    from prgflow.models import spec_from_name

    if not os.path.exists(spec) and spec.count(":") in (2, 3):
        arch, size, warps, *res = spec.split(":")
        if res and res[0] != "half":
            raise ConfigError(f"{spec!r}: the fourth field can only be 'half' (the 64 px variant)")
        return random_model(arch, size, warps, seed, resolution=64 if res else 128)
    if not os.path.exists(spec) and not _is_shipped(spec) and _is_architecture(spec):
        s = spec_from_name(spec)
        return random_model(s.arch, s.size, s.warps, seed, resolution=s.resolution)
    from prgflow.estimator import Estimator

    try:
        est = Estimator.from_pretrained(spec)
    except PRGFlowError:
        raise
    except Exception as err:  # a foreign loader's failure, reported in our terms
        raise ConfigError(f"cannot load model {spec!r}: {err}") from None
    model = getattr(est, "model", None)
    if not isinstance(model, nn.Module):
        raise DeployError(f"the estimator for {spec!r} exposes no torch model (.model) to export")
    model.eval()
    name = getattr(est, "name", None) or os.path.splitext(os.path.basename(spec))[0]
    gamma = getattr(est, "meta", {}).get("gamma") or "gamma1"  # a name, or three numbers (TrainConfig.gamma)
    return LoadedModel(model, str(name), int(getattr(model, "in_channels", 1)), pretrained=True, gamma=gamma)


def _is_architecture(name: str) -> bool:
    from prgflow.models import spec_from_name

    try:
        return spec_from_name(name).name == name  # exact round trip: a typo'd suffix is not an architecture
    except ConfigError:
        return False


def _is_shipped(name: str) -> bool:
    from prgflow.estimator import Estimator

    return name in [m["name"] for m in Estimator.list_pretrained()]


class FinalPrediction(nn.Module):
    """Wrap a PRGFlow network so that it returns only the last block's ``[B, 3]`` (what deployment needs)."""

    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)[-1]
