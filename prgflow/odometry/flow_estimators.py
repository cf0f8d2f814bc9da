"""One interface for every flow estimator the odometry can run: the deep
network, any classical baseline, the PX4Flow block matcher, the ground-truth oracle.

Convention: an estimator gets :class:`PatchPair` objects (two patches cut by
:mod:`prgflow.odometry.derotate`, plus where they came from) and returns
``[N, 3]`` label warps ``h = [s, tx, ty]`` (``x2 = (1 + s) x1 + 150 t`` patch
px about the patch centre; NaN rows = no estimate).  Names resolve
through :func:`prgflow.estimators.create_estimator` (``px4flow``, ``oracle``, a
classical baseline, a pretrained network, ``NAME+lk`` refined by Lucas-Kanade,
``NET@RUNTIME``; the grammar is in :mod:`prgflow.estimators.registry`).
"""

from __future__ import annotations

from typing import Callable, Protocol

import numpy as np

from prgflow.flightlog import FlightLog
from prgflow.odometry.derotate import PatchPair
from prgflow.registry import Registry

# the default (prgflow.estimators.registry): the shipped ResNet4 large network from its ONNX graph, refined by
# Lucas-Kanade; the network alone drifts 2.5-11 % of the path length on the simulated flights, refined 0.14-0.53 %
# (docs/results/fly_refined.md); pass "resnet4-t2s2-large" for the PyTorch network alone (the paper's pipeline)
from prgflow.estimators.registry import DEFAULT_ESTIMATOR  # noqa: E402 - the constant of this module's API


class FlowEstimator(Protocol):
    name: str
    estimates_zoom: bool  # False: s is always 0 (translation only), altitude must come from the altimeter

    def estimate_pairs(self, pairs: list[PatchPair]) -> np.ndarray: ...


class PatchEstimator:
    """Adapts anything with ``estimate(p1, p2) -> [3]`` (or batched ``[N, 3]``)."""

    def __init__(self, inner: object, name: str, batched: bool, estimates_zoom: bool = True) -> None:
        self.inner = inner
        self.name = name
        self.batched = batched
        self.estimates_zoom = estimates_zoom

    def estimate_pairs(self, pairs: list[PatchPair]) -> np.ndarray:
        if self.batched:
            p1 = np.stack([p.p1 for p in pairs])[..., None]
            p2 = np.stack([p.p2 for p in pairs])[..., None]
            return np.asarray(self.inner.estimate(p1, p2), float).reshape(len(pairs), 3)
        return np.stack([np.asarray(self.inner.estimate(p.p1, p.p2), float).reshape(3) for p in pairs])


FLOW_ESTIMATORS: Registry[Callable[[FlightLog], FlowEstimator]] = Registry("flow estimator")
FLOW_ESTIMATORS.add("px4flow", lambda log: build_flow_estimator("px4flow", log))
FLOW_ESTIMATORS.add("oracle", lambda log: build_flow_estimator("oracle", log))


def _baseline_names() -> list[str]:
    from prgflow.baselines import list_baselines

    return list_baselines()


def _pretrained_names() -> list[str]:
    from prgflow.estimators.registry import list_estimators

    return list_estimators(kind="network")


def available_estimators() -> dict[str, list[str]]:
    return {"odometry": FLOW_ESTIMATORS.names(), "classical": _baseline_names(), "pretrained": _pretrained_names()}


def build_flow_estimator(name: str, log: FlightLog | None = None, threads: int = 1) -> FlowEstimator:
    """The estimator called ``name`` (:func:`prgflow.estimators.create_estimator`); the error lists the names.

    The wrapped implementation runs as before: classical methods one pair per
    call, networks and ``NAME+lk`` on the batch of pairs, the oracle on the
    :class:`PatchPair` objects themselves (it needs ``log``).  ``threads``: the intra-op threads of
    an ONNX Runtime session (``NAME@RUNTIME``; PyTorch's are set process-wide by the caller).
    """
    from prgflow.deploy.runner import RuntimeConfig
    from prgflow.estimators.registry import create_estimator

    est = create_estimator(name, log=log, runtime_config=RuntimeConfig(threads=threads))
    kind = est.card.kind
    if kind == "oracle":
        return est.inner  # GroundTruthOracle: estimate_pairs on PatchPairs
    inner = est if kind in ("runtime", "cascade") else est.inner
    return PatchEstimator(inner, name, batched=est.batched_inner, estimates_zoom=est.card.estimates_zoom)
