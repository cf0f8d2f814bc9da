"""Turn a MODEL argument of the deploy commands into a network: shipped weights, a checkpoint path, or an untrained
architecture.

Names resolve through :func:`prgflow.estimators.create_estimator` (the grammar is in
:mod:`prgflow.estimators.registry`): a shipped model's plain name (``resnet4-t2s2-large``) is always its trained
weights; ``arch:NAME`` or ``ARCH:SIZE:WARPS[:half]`` (e.g. ``resnet:small:Tx2,Sx2``; ``:half`` for the 64 px
variant) give *random* weights: fine for speed, meaningless for accuracy.  The deploy commands keep one old
spelling: a plain architecture name that no shipped model has (``vanilla1-ps1-small-half``) means ``arch:NAME``.
"""

from __future__ import annotations

import os

from prgflow.deploy.loading import LoadedModel
from prgflow.errors import ConfigError, DeployError, PRGFlowError
from prgflow.estimator import Estimator
from prgflow.estimators.network import loaded_model
from prgflow.estimators.registry import ARCH_PREFIX, create_estimator, is_architecture_name


def load_model(spec: str, seed: int = 0) -> LoadedModel:
    """Resolve ``spec`` (see module docstring) to the network the deploy commands export and time."""
    name = spec
    if not os.path.exists(spec) and ":" not in spec and not _is_shipped(spec) and is_architecture_name(spec):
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


def _is_shipped(name: str) -> bool:
    return name in [m["name"] for m in Estimator.list_pretrained()]
