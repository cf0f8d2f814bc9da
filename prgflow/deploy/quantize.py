"""int8 post-training static quantisation with ONNX Runtime (QDQ or QOperator, per-channel weights).

Calibration pairs come from :class:`prgflow.data.stream.PairStream`, i.e. the
*training* distribution (the model's own warp range, gamma1 or gamma2, clean,
training split), never from the frozen test sets on which the accuracy change
is then reported.

Only the convolutions and fully-connected layers are quantised by default: the
IC-STN glue (3 x 3 warp composition, the sampling grid, GridSample) stays in
float, because a warp quantised to 1/128 of its range would cost more accuracy
than it saves time.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass

import numpy as np

from prgflow.errors import DeployError, InputError
from prgflow.io_utils import atomic_path
from prgflow.optional import require

log = logging.getLogger(__name__)

QUANT_FORMATS = ("qdq", "qoperator")
ACT_TYPES = ("uint8", "int8")
CALIBRATIONS = ("minmax", "entropy", "percentile")


@dataclass(frozen=True)
class QuantConfig:
    quant_format: str = "qdq"
    per_channel: bool = True
    activation_type: str = "uint8"  # U8S8 (uint8 activations, int8 weights): the fast pair on x86 VNNI
    weight_type: str = "int8"
    calibrate_method: str = "minmax"
    op_types: tuple[str, ...] = ("Conv", "Gemm")
    source: str = "embedded:train+procedural"
    gamma: str | tuple[float, float, float] = "gamma1"  # the calibration pairs' warp range: the model's training one
    n_pairs: int = 256
    batch: int = 32
    seed: int = 7
    # keep each block's last linear layer (RegressionHead.fc2: hidden -> 1-3 warp parameters) in float32:
    # a few hundred multiply-adds a block, and the int8 rounding of the regression output itself
    float_head: bool = False

    def describe(self) -> str:
        return (f"onnxruntime static int8, {self.quant_format.upper()}, act {self.activation_type}, weights "
                f"{self.weight_type} per-{'channel' if self.per_channel else 'tensor'}, {self.calibrate_method} "
                f"calibration on {self.n_pairs} {self.gamma} pairs of {self.source}, ops {','.join(self.op_types)}"
                + (", regression outputs (fc2) float32" if self.float_head else ""))


def calibration_batches(in_channels: int, cfg: QuantConfig) -> list[np.ndarray]:
    """``ceil(n_pairs / batch)`` float32 batches ``[b, 2C, 128, 128]`` from the training pair stream."""
    from prgflow.data.pairs import resolve_gamma
    from prgflow.data.stream import PairStream, StreamConfig

    if cfg.n_pairs < 1:
        raise InputError(f"calibration needs at least one pair, got n_pairs={cfg.n_pairs}")
    stream = PairStream(StreamConfig(source=cfg.source, gamma=resolve_gamma(cfg.gamma), grey=in_channels == 1,
                                     batch_size=min(cfg.batch, cfg.n_pairs), seed=cfg.seed, bank_size=16))
    out, n = [], 0
    for x, _ in stream:
        out.append(x.numpy().astype(np.float32) / 255.0)
        n += len(x)
        if n >= cfg.n_pairs:
            return out
    raise DeployError("the calibration stream ended early")  # pragma: no cover  (the stream is endless)


class PairCalibrationReader:
    """ONNX Runtime ``CalibrationDataReader`` over pre-cut calibration batches."""

    def __init__(self, input_name: str, batches: list[np.ndarray]) -> None:
        self.input_name = input_name
        self.batches = batches
        self._it = iter(batches)

    def get_next(self) -> dict[str, np.ndarray] | None:
        x = next(self._it, None)
        return None if x is None else {self.input_name: x}

    def rewind(self) -> None:
        self._it = iter(self.batches)


def head_nodes(onnx_path: str) -> list[str]:
    """Names of the blocks' regression-output Gemms (the exporter names them after ``RegressionHead.fc2``)."""
    onnx = require("onnx", "int8 quantisation", DeployError)

    names = [n.name for n in onnx.load(onnx_path).graph.node if n.op_type == "Gemm" and "/fc2/" in n.name]
    if not names:
        raise DeployError(f"no regression-head Gemm (fc2) in {onnx_path}; quantise without float_head")
    return names


def unshare_initializers(onnx_path: str) -> int:
    """Give every node its own copy of each initializer it shares with another node; rewrites the file, returns the copies made.

    The exporter stores equal constants once (e.g. a block's zero bias and a convolution's
    BN-folded zero bias), and the quantiser replaces a quantised op's bias by its int8 round
    trip *for every consumer*: a float32 layer (``float_head``) would read a dequantised bias.
    """
    onnx = require("onnx", "int8 quantisation", DeployError)

    model = onnx.load(onnx_path)
    g = model.graph
    inits = {i.name: i for i in g.initializer}
    seen: set[str] = set()
    copies = 0
    for node in g.node:
        for k, name in enumerate(node.input):
            if name not in inits:
                continue
            if name in seen:
                twin = onnx.TensorProto()
                twin.CopyFrom(inits[name])
                twin.name = f"{name}__{copies}"
                g.initializer.append(twin)
                node.input[k] = twin.name
                copies += 1
            else:
                seen.add(name)
    if copies:
        onnx.save(model, onnx_path)
    return copies


def quantize_model(fp32_path: str, in_channels: int, cfg: QuantConfig, out_path: str) -> str:
    """Quantise the ONNX graph at ``fp32_path``; returns ``out_path``."""
    ort = require("onnxruntime", "int8 quantisation", DeployError)
    from onnxruntime.quantization import CalibrationMethod, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    for value, allowed, what in ((cfg.quant_format, QUANT_FORMATS, "format"), (cfg.activation_type, ACT_TYPES, "activation type"),
                                 (cfg.weight_type, ACT_TYPES, "weight type"), (cfg.calibrate_method, CALIBRATIONS, "calibration")):
        if value not in allowed:
            raise InputError(f"unknown quantisation {what} {value!r}; use one of {allowed}")
    if not os.path.exists(fp32_path):
        raise DeployError(f"no fp32 ONNX graph at {fp32_path}; export it first")
    qtype = {"uint8": QuantType.QUInt8, "int8": QuantType.QInt8}
    method = {"minmax": CalibrationMethod.MinMax, "entropy": CalibrationMethod.Entropy, "percentile": CalibrationMethod.Percentile}
    graph_input = ort.InferenceSession(fp32_path, providers=["CPUExecutionProvider"]).get_inputs()[0]
    batches = calibration_batches(in_channels, cfg)
    static = graph_input.shape[0] if isinstance(graph_input.shape[0], int) else 0
    if static:  # a static-batch graph: re-cut the calibration pairs to its batch
        flat = np.concatenate(batches)
        batches = [flat[i:i + static] for i in range(0, len(flat) - static + 1, static)]
    reader = PairCalibrationReader(graph_input.name, batches)
    with atomic_path(out_path + ".pre.onnx") as pre, atomic_path(out_path) as tmp:
        quant_pre_process(fp32_path, pre, skip_symbolic_shape=False)  # shape inference + BN folding, as ORT recommends
        unshare_initializers(pre)
        float_nodes = head_nodes(pre) if cfg.float_head else []
        quantize_static(
            pre, tmp, reader,
            quant_format=QuantFormat.QDQ if cfg.quant_format == "qdq" else QuantFormat.QOperator,
            op_types_to_quantize=list(cfg.op_types), per_channel=cfg.per_channel,
            activation_type=qtype[cfg.activation_type], weight_type=qtype[cfg.weight_type],
            calibrate_method=method[cfg.calibrate_method], nodes_to_exclude=float_nodes,
            extra_options={"ActivationSymmetric": cfg.activation_type == "int8", "WeightSymmetric": True},
        )
    if os.path.exists(out_path + ".pre.onnx"):
        os.unlink(out_path + ".pre.onnx")
    log.info("quantised %s -> %s (%s)", fp32_path, out_path, cfg.describe())
    return out_path
