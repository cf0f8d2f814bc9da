"""A network's exported graph under an inference runtime (``NAME@RUNTIME``) as a :class:`PairEstimator`.

Wraps the deploy :class:`~prgflow.deploy.runtimes.Runner` unchanged
(``RUNTIMES.get(runtime)(model, RuntimeConfig) -> Runner``; the graph is
exported, and for int8 quantised, when the estimator is built).  The input
path is the network's: float patches in [0, 1], luma for grey networks.
"""

from __future__ import annotations

import numpy as np

from prgflow.estimators.patches import flat_pair, match_channels
from prgflow.estimators.protocol import EstimatorCard

ONNX_PACKAGES = ("onnx", "onnxruntime")  # export (with its parity check) and the ONNX Runtime graphs


def runtime_packages(runtime: str) -> tuple[str, ...]:
    """The optional packages (:mod:`prgflow.optional`) that runtime ``runtime`` needs."""
    if runtime == "torch":
        return ()
    if runtime.startswith("tflite"):
        return ("litert_torch", "ai_edge_litert") + (("ai_edge_quantizer",) if "int8" in runtime else ())
    if runtime.startswith("openvino"):
        return (*ONNX_PACKAGES, "openvino")
    return ONNX_PACKAGES


def runtime_names() -> list[str]:
    from prgflow.deploy.runtimes import RUNTIMES

    return RUNTIMES.names()


class RuntimeEstimator:
    """``estimate`` = the runner on ``[N, 2C, 128, 128]``; ``.runner`` is the deploy Runner (artifact, notes)."""

    batched_inner = True

    def __init__(self, runner, network, card: EstimatorCard) -> None:
        self.runner = runner
        self.inner = runner
        self.network = network  # the NetworkEstimator it was exported from (None: a bare runner, runner_estimator)
        self.card = card
        self.name = card.name

    def estimate(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        a, b = flat_pair(p1, p2)
        grey = self.card.grey  # the network's
        x = np.concatenate([match_channels(a, grey), match_channels(b, grey)], axis=-1).transpose(0, 3, 1, 2)
        return np.asarray(self.runner(np.ascontiguousarray(x, np.float32)), np.float64).reshape(len(a), 3)

    def __repr__(self) -> str:
        return f"RuntimeEstimator({self.name!r})"


def runtime_estimator(name: str, network, runtime: str, runtime_config=None) -> RuntimeEstimator:
    """``network`` (a NetworkEstimator) exported and run under ``runtime`` (:data:`prgflow.deploy.runtimes.RUNTIMES`)."""
    from prgflow.deploy.runtimes import RUNTIMES, RuntimeConfig
    from prgflow.estimators.network import loaded_model

    runner = RUNTIMES.get(runtime)(loaded_model(network), runtime_config or RuntimeConfig())
    nc = network.card
    card = EstimatorCard(name, "runtime", f"{nc.description}, exported: {runtime} ({runner.notes})",
                         parts=(*nc.parts, runtime), resolution=nc.resolution, grey=nc.grey, trained=nc.trained,
                         blank=nc.blank, requires=runtime_packages(runtime))
    return RuntimeEstimator(runner, network, card)


def runner_estimator(name: str, runner, grey: bool) -> RuntimeEstimator:
    """A bare runner (``fn(x [N, 2C, 128, 128] float32) -> [N, 3]``, e.g. a deploy Runner of an exported graph)
    as a :class:`PairEstimator`; ``grey``: whether the network behind it takes luma (``C = 1``)."""
    card = EstimatorCard(name, "runtime", f"runner {name} of an exported network", parts=(name,), grey=grey,
                         blank="finite")
    return RuntimeEstimator(runner, None, card)
