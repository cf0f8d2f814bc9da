"""Turn a MODEL argument into a network: shipped weights, a checkpoint path, or an untrained architecture.

Names resolve through :func:`prgflow.estimators.create_estimator` (the grammar
is in :mod:`prgflow.estimators.registry`): a shipped model's plain name
(``resnet4-t2s2-large``) is always its trained weights; ``arch:NAME`` or
``ARCH:SIZE:WARPS[:half]`` (e.g. ``resnet:small:Tx2,Sx2``; ``:half`` for the
64 px variant) give *random* weights: fine for speed, meaningless for
accuracy.  The deploy commands keep one old spelling: a plain architecture
name that no shipped model has (``vanilla1-ps1-small-half``) means
``arch:NAME``.  Random networks have their zero-initialised last layers
(IC-STN identity start) re-drawn from a seeded normal so that the warps
between blocks are not the identity, which keeps parity checks and
quantisation ranges honest.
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
    """Resolve ``spec`` (see module docstring) to the network the deploy commands export and time."""
    from prgflow.estimators.network import loaded_model
    from prgflow.estimators.registry import ARCH_PREFIX, create_estimator

    name = spec
    if not os.path.exists(spec) and ":" not in spec and not _is_shipped(spec) and _is_architecture(spec):
        name = ARCH_PREFIX + spec  # the old plain spelling of an untrained architecture
    try:
        est = create_estimator(name, seed=seed)
    except PRGFlowError:
        raise
    except Exception as err:  # a foreign loader's failure, reported in our terms
        raise ConfigError(f"cannot load model {spec!r}: {err}") from None
    if est.card.kind != "network":
        raise DeployError(f"{spec!r} is a {est.card.kind} estimator, not a network; export and the runtimes take a "
                          "shipped model name, a run folder, a .safetensors file or arch:ARCHITECTURE")
    return loaded_model(est)


def _is_architecture(name: str) -> bool:
    from prgflow.estimators.registry import is_architecture_name

    return is_architecture_name(name)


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
