"""A trained (or, with ``arch:``, a seeded random) PRGFlow network as a :class:`PairEstimator`.

Wraps :class:`prgflow.estimator.Estimator` unchanged: the same input path
(float patches, luma for grey networks), the same batches, the same numbers.
"""

from __future__ import annotations

import os

import numpy as np

from prgflow.estimators.patches import flat_pair
from prgflow.estimators.protocol import EstimatorCard


class NetworkEstimator:
    """``estimate`` = :meth:`Estimator.estimate` on ``[N, ...]`` batches; ``estimate_with_score`` adds its confidence."""

    batched_inner = True

    def __init__(self, estimator, card: EstimatorCard, gamma="gamma1") -> None:
        self.inner = estimator  # prgflow.estimator.Estimator
        self.card = card
        self.name = card.name
        self.gamma = gamma  # the warp range it was trained on (calibrates int8 exports)

    @property
    def model(self):
        return self.inner.model

    def estimate(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        a, b = flat_pair(p1, p2)
        return np.asarray(self.inner.estimate(a, b), np.float64).reshape(len(a), 3)

    def estimate_with_score(self, p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(h [N, 3], confidence [N])``: the calibrated confidence of the unrefined estimate (0..1)."""
        return self.inner.estimate_with_confidence(p1, p2, refine=False)

    def __repr__(self) -> str:
        return f"NetworkEstimator({self.name!r})"


def _card(name: str, spec, trained: bool, what: str) -> EstimatorCard:
    return EstimatorCard(name, "network", f"{what}: {spec.display}, PyTorch", parts=(spec.name,),
                         resolution=spec.resolution, grey=spec.in_channels == 1, trained=trained, blank="finite",
                         requires=("torch",))


def pretrained_network(name_or_path: str, device=None) -> NetworkEstimator:
    """Shipped weights by name, a run folder or a ``.safetensors`` file (:meth:`Estimator.from_pretrained`)."""
    from prgflow.estimator import Estimator

    est = Estimator.from_pretrained(name_or_path, device=device)
    gamma = est.meta.get("gamma") or "gamma1"  # a name, or three numbers (TrainConfig.gamma)
    return NetworkEstimator(est, _card(name_or_path, est.spec, True, f"trained network {est.name}"), gamma)


def random_network(arch: str, size: str, warps: str, resolution: int, name: str, seed: int = 0,
                   device=None) -> NetworkEstimator:
    """An architecture with seeded random weights (:func:`prgflow.deploy.loading.random_model`): speed only.

    It stays on the CPU unless ``device`` names another (it serves speed and export checks).
    """
    from prgflow.deploy.loading import random_model
    from prgflow.estimator import Estimator, resolve_device

    dev = resolve_device("cpu" if device is None else device)
    lm = random_model(arch, size, warps, seed, resolution=resolution)
    spec = lm.module.spec
    est = Estimator(lm.module.to(dev), spec, lm.name, dev, {"pretrained": False, "seed": seed})
    return NetworkEstimator(est, _card(name, spec, False, f"untrained architecture (random weights, seed {seed})"))


def module_network(model, name: str) -> NetworkEstimator:
    """An in-memory PRGFlow module (a run being trained, evaluated or published) as a :class:`NetworkEstimator`.

    ``model`` must carry its ``spec`` (:func:`prgflow.models.create_model` sets it); it runs on the device
    its parameters are on, and its train / eval mode is left to the caller.
    """
    from prgflow.errors import InputError
    from prgflow.estimator import Estimator

    spec = getattr(model, "spec", None)
    if spec is None:
        raise InputError(f"{name}: the module has no .spec; build it with prgflow.models.create_model")
    device = next(model.parameters()).device
    est = Estimator(model, spec, name, device, {})
    return NetworkEstimator(est, _card(name, spec, True, f"network {name}"))


def loaded_model(net: NetworkEstimator):
    """The deploy view of a network (:class:`prgflow.deploy.loading.LoadedModel`): module, name, channels, gamma."""
    from prgflow.deploy.loading import LoadedModel

    model = net.inner.model
    model.eval()
    name = net.inner.name or os.path.splitext(os.path.basename(net.name))[0]
    return LoadedModel(model, str(name), int(getattr(model, "in_channels", 1)), pretrained=net.card.trained,
                       gamma=net.gamma)
