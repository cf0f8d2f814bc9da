"""Export a PRGFlow network to ONNX (static or dynamic batch) and check parity against PyTorch.

Convention: the graph input ``x`` is float32 ``[B, 2C, 128, 128]`` in [0, 1]
(P1's channels, then P2's); the output ``h`` is ``[B, 3]`` = ``[s, tx, ty]`` in
the normalised coordinates of the 300 px crop (prgflow.data.pairs).  The warping
between blocks (IC-STN) is part of the graph: separable bilinear products for T/S/PS
stacks (by default in the lean form of prgflow.deploy.lean_graph, ``lean=False`` for
prgflow.deploy.graph's), else ``GridSample``, which needs opset >= 16.
"""

from __future__ import annotations

import logging
import warnings
from collections import Counter
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from prgflow.deploy.graph import SEPARABLE_KINDS, DeployNet
from prgflow.deploy.lean_graph import LeanDeployNet
from prgflow.deploy.loading import FinalPrediction
from prgflow.errors import DeployError, InputError
from prgflow.io_utils import atomic_path
from prgflow.optional import require

log = logging.getLogger(__name__)

MIN_OPSET = 16  # GridSample entered the ONNX standard at opset 16
INPUT_NAME, OUTPUT_NAME = "x", "h"


@dataclass(frozen=True)
class ExportConfig:
    opset: int = 17
    dynamic_batch: bool = True  # False: static batch of ``batch`` (what TFLite / Edge TPU want)
    batch: int = 1
    exporter: str = "torchscript"  # "torchscript" (fast, stable) or "dynamo" (torch.export based)
    # max |ONNX - PyTorch| on the label, crop-normalised units: 1e-3 = 0.09 paper px of zoom, 0.064 px of shift.
    # Float32 rounding differs between the runtimes (folded BN, other convolution algorithms), and in a trained
    # stack each block's rounding moves the next block's warp, so random-noise inputs reach 1e-4 (seen: 1.6e-4
    # for resnet4-t2s2-large after 12,000 steps); a wrong export is off by orders of magnitude more.
    parity_atol: float = 1e-3
    warp: str = "separable"  # "separable" (prgflow.deploy.graph, T/S/PS stacks) or "gridsample" (the network's own)
    # separable warp only: the lean graph (prgflow.deploy.lean_graph, about half the nodes) or DeployNet (whose
    # tensors stay small enough for full int8, the TFLite path's graph)
    lean: bool = True


@dataclass(frozen=True)
class ExportReport:
    path: str
    opset: int
    dynamic_batch: bool
    op_types: dict[str, int]
    parity_max_abs: float


def example_input(in_channels: int, batch: int = 1, seed: int = 0) -> torch.Tensor:
    return torch.rand(batch, 2 * in_channels, 128, 128, generator=torch.Generator().manual_seed(seed))


def export_onnx(net: nn.Module, path: str, in_channels: int, cfg: ExportConfig = ExportConfig()) -> ExportReport:
    """Write ``net``'s final prediction as an ONNX graph at ``path`` and check it against PyTorch."""
    if cfg.opset < MIN_OPSET:
        raise InputError(f"opset {cfg.opset} has no GridSample (the warp between blocks); use opset >= {MIN_OPSET}")
    if cfg.exporter == "torchscript" and cfg.opset > max_opset():
        raise InputError(f"opset {cfg.opset} is beyond what the installed exporter writes; use opset {MIN_OPSET}-{max_opset()}")
    if cfg.batch < 1:
        raise InputError(f"batch must be >= 1, got {cfg.batch}")
    require("onnx", "ONNX export", DeployError)  # torch.onnx writes the graph with it
    require("onnxruntime", "ONNX export (its parity check)", DeployError)
    if cfg.exporter == "dynamo":
        require("onnxscript", "the dynamo ONNX exporter", DeployError)
    wrapped = deploy_module(net, cfg.warp, cfg.lean)
    x = example_input(in_channels, cfg.batch)
    with atomic_path(path) as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        kwargs: dict = dict(input_names=[INPUT_NAME], output_names=[OUTPUT_NAME], opset_version=cfg.opset)
        if cfg.exporter == "torchscript":
            if cfg.dynamic_batch:
                kwargs["dynamic_axes"] = {INPUT_NAME: {0: "batch"}, OUTPUT_NAME: {0: "batch"}}
            torch.onnx.export(wrapped, (x,), tmp, dynamo=False, **kwargs)
        elif cfg.exporter == "dynamo":
            if cfg.dynamic_batch:
                kwargs["dynamic_shapes"] = ({0: torch.export.Dim("batch", min=1, max=4096)},)
            torch.onnx.export(wrapped, (x,), tmp, dynamo=True, external_data=False, verbose=False, **kwargs)
        else:
            raise InputError(f"unknown exporter {cfg.exporter!r}; use 'torchscript' or 'dynamo'")
        # checked before the rename: a failed export leaves an existing file at ``path`` as it was
        ops = op_types(tmp)
        warp_op = "GridSample" if isinstance(wrapped, FinalPrediction) else "MatMul"
        if warp_op not in ops and len(getattr(net, "blocks", ())) > 1 and getattr(net, "inverse_compositional", False):
            raise DeployError(f"{path}: an IC-STN stack was exported without {warp_op}; the warp between blocks is missing")
        # parity against the network *as trained* (its own grid_sample forward), not against the rewrite
        err = parity(FinalPrediction(net).eval(), tmp, in_channels, batches=(1, 3) if cfg.dynamic_batch else (cfg.batch,))
        if err > cfg.parity_atol:
            raise DeployError(f"ONNX and PyTorch differ by {err:.2e} (> {cfg.parity_atol:.0e}); the export is wrong")
    log.info("exported %s (opset %d, %s batch), parity %.2e", path, cfg.opset, "dynamic" if cfg.dynamic_batch else "static", err)
    return ExportReport(path, cfg.opset, cfg.dynamic_batch, dict(ops), err)


def max_opset() -> int:
    """The highest opset the installed TorchScript exporter writes (20 where torch does not say)."""
    try:
        from torch.onnx import _constants
    except ImportError:  # pragma: no cover - a torch without the constants module
        return 20
    return int(getattr(_constants, "ONNX_TORCHSCRIPT_EXPORTER_MAX_OPSET", 20))


def deploy_module(net: nn.Module, warp: str, lean: bool = False) -> nn.Module:
    """The module that is exported: the separable rewrite where it applies (``lean``: the ONNX one), else the network itself."""
    if warp == "separable" and all(k in SEPARABLE_KINDS for k in getattr(net, "kinds", ("?",))):
        return (LeanDeployNet(net) if lean else DeployNet(net)).eval()
    if warp in ("separable", "gridsample"):
        return FinalPrediction(net).eval()
    raise InputError(f"unknown warp implementation {warp!r}; use 'separable' or 'gridsample'")


def op_types(path: str) -> Counter:
    """Operator types of an ONNX graph (including nested function bodies)."""
    onnx = require("onnx", "reading an ONNX graph", DeployError)

    model = onnx.load(path, load_external_data=False)
    ops = Counter(n.op_type for n in model.graph.node)
    for f in model.functions:
        ops.update(n.op_type for n in f.node)
    return ops


@torch.no_grad()
def parity(wrapped: nn.Module, path: str, in_channels: int, batches: tuple[int, ...] = (1,), threads: int = 1) -> float:
    """Max abs difference between ONNX Runtime and PyTorch outputs on random inputs of each batch size."""
    ort = require("onnxruntime", "the ONNX Runtime parity check", DeployError)

    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    sess = ort.InferenceSession(path, so, providers=["CPUExecutionProvider"])
    worst = 0.0
    for i, b in enumerate(batches):
        x = example_input(in_channels, b, seed=100 + i)
        ref = wrapped(x).numpy()
        got = sess.run(None, {INPUT_NAME: x.numpy()})[0]
        worst = max(worst, float(np.abs(got - ref).max()))
    return worst
