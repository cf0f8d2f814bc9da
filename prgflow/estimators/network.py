"""A trained (or, with ``arch:``, a seeded random) PRGFlow network as a :class:`PairEstimator`.

Wraps :class:`prgflow.estimator.Estimator` unchanged: the same input path
(float patches, luma for grey networks), the same batches, the same numbers.
"""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np

from prgflow.estimators.patches import flat_pair
from prgflow.estimators.presmooth import DEFAULT_PRESMOOTHING, PreSmoothing, presmooth_pair
from prgflow.estimators.protocol import EstimatorCard


class NetworkEstimator:
    """``estimate`` = :meth:`Estimator.estimate` on ``[N, ...]`` batches; ``estimate_with_score`` adds its confidence."""

    batched_inner = True

    def __init__(self, estimator, card: EstimatorCard, gamma="gamma1", presmooth: PreSmoothing | None = None) -> None:
        self.inner = estimator  # prgflow.estimator.Estimator
        self.card = replace(card, presmooth=presmooth is not None)
        self.name = card.name
        self.gamma = gamma  # the warp range it was trained on (calibrates int8 exports)
        self.presmooth = presmooth  # None: the network sees the patches as given

    @property
    def model(self):
        return self.inner.model

    def estimate(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        a, b = flat_pair(p1, p2)
        if self.presmooth is not None:
            a, b = presmooth_pair(a, b, self.presmooth)
        return np.asarray(self.inner.estimate(a, b), np.float64).reshape(len(a), 3)

    def estimate_with_score(self, p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(h [N, 3], confidence [N])``: the calibrated confidence of the unrefined estimate (0..1), scored on
        the patches as given (:func:`prgflow.estimators.refined.confidence_of_estimate`)."""
        from prgflow.estimators.refined import confidence_of_estimate

        h = self.estimate(p1, p2)
        return h, confidence_of_estimate(h, p1, p2)

    def __repr__(self) -> str:
        return f"NetworkEstimator({self.name!r})"


def _card(name: str, spec, trained: bool, what: str) -> EstimatorCard:
    return EstimatorCard(name, "network", f"{what}: {spec.display}, PyTorch", parts=(spec.name,),
                         resolution=spec.resolution, grey=spec.in_channels == 1, trained=trained, blank="finite",
                         requires=("torch",))


def pretrained_network(name_or_path: str, device=None,
                       presmooth: PreSmoothing | None = DEFAULT_PRESMOOTHING) -> NetworkEstimator:
    """Shipped weights by name, a run folder or a ``.safetensors`` file (:meth:`Estimator.from_pretrained`).

    ``presmooth``: the noise-adaptive pre-smoothing of its input (:mod:`prgflow.estimators.presmooth`);
    ``None`` feeds the network the patches as given, as in training and in the paper's protocol.
    """
    from prgflow.estimator import Estimator

    est = Estimator.from_pretrained(name_or_path, device=device)
    gamma = est.meta.get("gamma") or "gamma1"  # a name, or three numbers (TrainConfig.gamma)
    what = f"trained network {est.name}" + (", noise-adaptive pre-smoothing" if presmooth is not None else "")
    return NetworkEstimator(est, _card(name_or_path, est.spec, True, what), gamma, presmooth)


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
    its parameters are on, and its train / eval mode is left to the caller.  No pre-smoothing: training,
    validation and the paper's experiments measure the network itself.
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
