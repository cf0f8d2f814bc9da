"""A network's exported graph under an inference runtime (``NAME@RUNTIME``) as a :class:`PairEstimator`.

Wraps the deploy :class:`~prgflow.deploy.runner.Runner` unchanged
(``RUNTIMES.get(runtime)(model, RuntimeConfig) -> Runner``; the graph is
exported, and for int8 quantised, when the estimator is built).  A shipped
model that ships its graph (:mod:`prgflow.shipped`) runs as ``NAME@ort-fp32``
from that graph, without PyTorch and without an export
(:func:`shipped_graph_estimator`).  The input path is the network's: float
patches in [0, 1], luma for grey networks, noisy pairs pre-smoothed as the
network's (:mod:`prgflow.estimators.presmooth`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from prgflow.estimators.patches import flat_pair, match_channels
from prgflow.estimators.presmooth import DEFAULT_PRESMOOTHING, PreSmoothing, presmooth_pair
from prgflow.estimators.protocol import EstimatorCard

ONNX_PACKAGES = ("onnx", "onnxruntime")  # export (with its parity check) and the ONNX Runtime graphs


def runtime_packages(runtime: str) -> tuple[str, ...]:
    """The optional packages (:mod:`prgflow.optional`) that running a network under ``runtime`` needs: PyTorch
    (the network is exported when the estimator is built) and the runtime's own.  A shipped graph needs only
    ONNX Runtime (:func:`shipped_graph_estimator`)."""
    if runtime == "torch":
        return ("torch",)
    if runtime.startswith("tflite"):
        return ("torch", "litert_torch", "ai_edge_litert") + (("ai_edge_quantizer",) if "int8" in runtime else ())
    if runtime.startswith("openvino"):
        return ("torch", *ONNX_PACKAGES, "openvino")
    return ("torch", *ONNX_PACKAGES)


def runtime_names() -> list[str]:
    from prgflow.deploy.runtimes import RUNTIMES

    return RUNTIMES.names()


class RuntimeEstimator:
    """``estimate`` = the runner on ``[N, 2C, 128, 128]``; ``.runner`` is the deploy Runner (artifact, notes)."""

    batched_inner = True

    def __init__(self, runner, network, card: EstimatorCard, presmooth: PreSmoothing | None = None) -> None:
        self.runner = runner
        self.inner = runner
        self.network = network  # the NetworkEstimator it was exported from (None: a bare runner, runner_estimator)
        self.card = replace(card, presmooth=presmooth is not None)
        self.name = card.name
        self.presmooth = presmooth  # prgflow.estimators.presmooth; None: the graph sees the patches as given

    def estimate(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        a, b = flat_pair(p1, p2)
        if self.presmooth is not None:
            a, b = presmooth_pair(a, b, self.presmooth)
        grey = self.card.grey  # the network's
        x = np.concatenate([match_channels(a, grey), match_channels(b, grey)], axis=-1).transpose(0, 3, 1, 2)
        return np.asarray(self.runner(np.ascontiguousarray(x, np.float32)), np.float64).reshape(len(a), 3)

    def estimate_with_score(self, p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(h [N, 3], confidence [N])``: the calibrated confidence of the unrefined estimate (0..1), as a
        network's (:func:`prgflow.refinement.hybrid.estimate_confidence`)."""
        from prgflow.estimators.refined import confidence_of_estimate

        h = self.estimate(p1, p2)
        return h, confidence_of_estimate(h, p1, p2)

    def __repr__(self) -> str:
        return f"RuntimeEstimator({self.name!r})"


def runtime_estimator(name: str, network, runtime: str, runtime_config=None) -> RuntimeEstimator:
    """``network`` (a NetworkEstimator) exported and run under ``runtime`` (:data:`prgflow.deploy.runtimes.RUNTIMES`)."""
    from prgflow.deploy.runtimes import RUNTIMES
    from prgflow.deploy.runner import RuntimeConfig
    from prgflow.estimators.network import loaded_model

    runner = RUNTIMES.get(runtime)(loaded_model(network), runtime_config or RuntimeConfig())
    nc = network.card
    card = EstimatorCard(name, "runtime", f"{nc.description}, exported: {runtime} ({runner.notes})",
                         parts=(*nc.parts, runtime), resolution=nc.resolution, grey=nc.grey, trained=nc.trained,
                         blank=nc.blank, requires=runtime_packages(runtime))
    return RuntimeEstimator(runner, network, card, network.presmooth)  # the same input as the network


def runner_estimator(name: str, runner, grey: bool) -> RuntimeEstimator:
    """A bare runner (``fn(x [N, 2C, 128, 128] float32) -> [N, 3]``, e.g. a deploy Runner of an exported graph)
    as a :class:`PairEstimator`; ``grey``: whether the network behind it takes luma (``C = 1``)."""
    card = EstimatorCard(name, "runtime", f"runner {name} of an exported network", parts=(name,), grey=grey,
                         blank="finite")
    return RuntimeEstimator(runner, None, card)


def shipped_graph_estimator(name: str, net_name: str, runtime_config=None,
                            presmooth: PreSmoothing | None = DEFAULT_PRESMOOTHING) -> RuntimeEstimator:
    """Shipped model ``net_name``'s own ONNX graph (:func:`prgflow.shipped.shipped_graph`) under ONNX Runtime fp32.

    No PyTorch: the card comes from the model's config.json, the graph from its folder.  ``presmooth`` as
    :func:`prgflow.estimators.network.pretrained_network`'s.
    """
    from prgflow.deploy.runner import RuntimeConfig, ort_runner
    from prgflow.errors import DeployError
    from prgflow.optional import require
    from prgflow.shipped import GRAPH_RUNTIME, shipped_config, shipped_graph

    graph = shipped_graph(net_name)
    if graph is None:
        raise DeployError(f"{net_name} ships no ONNX graph; {name} needs the network exported (pip install -e \".[onnx]\")")
    path, info = graph
    ort = require("onnxruntime", f"{name} (the shipped ONNX graph)", DeployError)
    cfg = shipped_config(net_name)
    notes = (f"onnxruntime {ort.__version__}, fp32, shipped lean graph (opset {info.get('opset', '?')}, parity "
             f"{float(info.get('parity_max_abs', float('nan'))):.1e} against PyTorch)")
    runner = ort_runner(GRAPH_RUNTIME, path, runtime_config or RuntimeConfig(), notes)
    what = f"{cfg['arch']} {cfg['size']} {cfg['warps']}" + (" at half resolution" if int(cfg.get("resolution", 128)) != 128 else "")
    smooth = ", noise-adaptive pre-smoothing" if presmooth is not None else ""
    card = EstimatorCard(name, "runtime", f"trained network {net_name} ({what}){smooth}, {notes}",
                         parts=(net_name, GRAPH_RUNTIME), resolution=int(cfg.get("resolution", 128)),
                         grey=bool(cfg.get("grey", True)), trained=True, blank="finite", requires=("onnxruntime",))
    return RuntimeEstimator(runner, None, card, presmooth)
