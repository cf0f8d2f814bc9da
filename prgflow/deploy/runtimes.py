"""A registry of inference runtimes: ``RUNTIMES.get(name)(model, cfg) -> Runner``.

A :class:`Runner` is a callable ``runner(x) -> h``.

Convention: ``x`` is float32 ``[B, 2C, 128, 128]`` in [0, 1] (P1's channels,
then P2's), ``h`` is float64 ``[B, 3]`` = ``[s, tx, ty]``, crop-normalised
(prgflow.data.pairs).  Static-shape runners (TFLite) accept any ``B`` and loop
over their fixed batch.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import torch

from prgflow.deploy.loading import FinalPrediction, LoadedModel
from prgflow.errors import DeployError, InputError
from prgflow.optional import require
from prgflow.registry import Registry


@dataclass
class RuntimeConfig:
    threads: int = 1
    workdir: str = ""  # where exported graphs go; empty = a fresh temporary folder
    calibration: str = "embedded:train+procedural"  # image source for int8 calibration (training distribution)
    calibration_pairs: int = 256
    static_batch: int = 1  # batch the static-shape formats (TFLite) are built for
    ort_options: dict[str, str] = field(default_factory=dict)  # extra session config entries


@dataclass
class Runner:
    name: str
    fn: Callable[[np.ndarray], np.ndarray]
    artifact: str = ""  # the exported file, if any
    notes: str = ""

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.fn(check_batch(x))


RUNTIMES: Registry[Callable[[LoadedModel, RuntimeConfig], Runner]] = Registry("runtime")


def check_batch(x: np.ndarray) -> np.ndarray:
    if not isinstance(x, np.ndarray) or x.ndim != 4 or x.shape[2:] != (128, 128):
        raise InputError(f"runtime input must be a float32 array [B, 2C, 128, 128], got {getattr(x, 'shape', type(x))}")
    return np.ascontiguousarray(x, dtype=np.float32)


def network_input(p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """Patches ``[N, 128, 128, C]`` uint8 twice -> ``[N, 2C, 128, 128]`` float32 in [0, 1]."""
    if p1.shape != p2.shape or p1.ndim != 4:
        raise InputError(f"need two [N, 128, 128, C] patch arrays of one shape, got {p1.shape} and {p2.shape}")
    x = np.concatenate([p1, p2], axis=-1).transpose(0, 3, 1, 2)
    return np.ascontiguousarray(x, dtype=np.float32) / 255.0


def workdir(cfg: RuntimeConfig) -> str:
    if not cfg.workdir:
        cfg.workdir = tempfile.mkdtemp(prefix="prgflow-deploy-")
    os.makedirs(cfg.workdir, exist_ok=True)
    return cfg.workdir


@RUNTIMES.register("torch")
def torch_runtime(model: LoadedModel, cfg: RuntimeConfig) -> Runner:
    """PyTorch eager, fp32, ``torch.inference_mode``; threads set process-wide."""
    torch.set_num_threads(cfg.threads)
    net = FinalPrediction(model.module).eval()

    def run(x: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            return net(torch.from_numpy(x)).numpy().astype(np.float64)

    return Runner("torch", run, notes=f"torch {torch.__version__}, eager fp32")


def ort_session(path: str, cfg: RuntimeConfig):
    ort = require("onnxruntime", "the ONNX Runtime runtimes", DeployError)

    so = ort.SessionOptions()
    so.intra_op_num_threads = cfg.threads
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    for k, v in cfg.ort_options.items():
        so.add_session_config_entry(k, v)
    return ort.InferenceSession(path, so, providers=["CPUExecutionProvider"])


def in_static_batches(fn: Callable[[np.ndarray], np.ndarray], batch: int) -> Callable[[np.ndarray], np.ndarray]:
    """Run ``fn`` (fixed batch ``batch``) over any number of pairs, zero-padding the last chunk."""

    def run(x: np.ndarray) -> np.ndarray:
        outs = []
        for i in range(0, len(x), batch):
            chunk = x[i:i + batch]
            n = len(chunk)
            if n < batch:
                chunk = np.concatenate([chunk, np.zeros((batch - n, *chunk.shape[1:]), chunk.dtype)])
            outs.append(np.asarray(fn(chunk))[:n])
        return np.concatenate(outs).astype(np.float64)

    return run


def ort_runner(name: str, path: str, cfg: RuntimeConfig, notes: str) -> Runner:
    sess = ort_session(path, cfg)
    graph_input = sess.get_inputs()[0]
    # looked up once: at batch 1 the small graphs take 0.15-0.35 ms, and every attribute read of the bindings counts
    feed, outputs = graph_input.name, [sess.get_outputs()[0].name]

    def run(x: np.ndarray) -> np.ndarray:
        return sess.run(outputs, {feed: x})[0].astype(np.float64)

    static = graph_input.shape[0] if isinstance(graph_input.shape[0], int) else 0
    return Runner(name, in_static_batches(run, static) if static else run, path, notes)


def fp32_onnx(model: LoadedModel, cfg: RuntimeConfig, warp: str = "separable") -> str:
    from prgflow.deploy.onnx_export import ExportConfig, export_onnx

    path = os.path.join(workdir(cfg), f"{model.name}.fp32.{warp}.onnx")
    if not os.path.exists(path):
        export_onnx(model.module, path, model.in_channels, ExportConfig(dynamic_batch=True, warp=warp))
    return path


def _ort_fp32(name: str, warp: str):
    def factory(model: LoadedModel, cfg: RuntimeConfig) -> Runner:
        ort = require("onnxruntime", f"the {name} runtime", DeployError)

        graph = "lean separable graph" if warp == "separable" else f"{warp} warp"
        return ort_runner(name, fp32_onnx(model, cfg, warp), cfg, f"onnxruntime {ort.__version__}, fp32, {graph}")

    return factory


RUNTIMES.add("ort-fp32", _ort_fp32("ort-fp32", "separable"))
RUNTIMES.add("ort-fp32-gridsample", _ort_fp32("ort-fp32-gridsample", "gridsample"))


def int8_onnx(model: LoadedModel, cfg: RuntimeConfig, name: str = "ort-int8", **qcfg_kwargs) -> tuple[str, str]:
    """``(path, description)`` of the model quantised by ONNX Runtime (QDQ unless ``quant_format`` says otherwise)."""
    from prgflow.deploy.quantize import QuantConfig, quantize_model

    qcfg = QuantConfig(source=cfg.calibration, gamma=model.gamma, n_pairs=cfg.calibration_pairs,
                       **({"quant_format": "qdq"} | qcfg_kwargs))
    path = os.path.join(workdir(cfg), f"{model.name}.{name}.onnx")
    if not os.path.exists(path):  # one quantisation per model and workdir
        quantize_model(fp32_onnx(model, cfg), model.in_channels, qcfg, path)
    return path, qcfg.describe()


def _ort_int8(name: str, qcfg_kwargs: dict):
    def factory(model: LoadedModel, cfg: RuntimeConfig) -> Runner:
        path, notes = int8_onnx(model, cfg, name, **qcfg_kwargs)
        return ort_runner(name, path, cfg, notes)

    return factory


# int8 variants (the search for an int8 path that beats fp32 on AVX-512 VNNI; docs/deployment.md)
RUNTIMES.add("ort-int8", _ort_int8("ort-int8", dict(quant_format="qdq")))
RUNTIMES.add("ort-int8-qop", _ort_int8("ort-int8-qop", dict(quant_format="qoperator")))
RUNTIMES.add("ort-int8-s8s8", _ort_int8("ort-int8-s8s8", dict(quant_format="qdq", activation_type="int8")))


def _openvino(name: str, int8: bool, precision: str = "f32"):
    def factory(model: LoadedModel, cfg: RuntimeConfig) -> Runner:
        from prgflow.deploy.openvino_runtime import openvino_runner_fn

        path = int8_onnx(model, cfg)[0] if int8 else fp32_onnx(model, cfg)
        fn, notes = openvino_runner_fn(path, cfg.threads, precision)
        return Runner(name, fn, path, notes + (", the QDQ int8 graph of ort-int8" if int8 else ", the fp32 graph, lean separable"))

    return factory


# OpenVINO (optional extra prgflow[openvino]) on the same ONNX graphs
RUNTIMES.add("openvino-fp32", _openvino("openvino-fp32", int8=False))
RUNTIMES.add("openvino-bf16", _openvino("openvino-bf16", int8=False, precision="bf16"))  # AMX where the CPU has it
RUNTIMES.add("openvino-int8", _openvino("openvino-int8", int8=True))


def fp32_tflite(model: LoadedModel, cfg: RuntimeConfig) -> str:
    """Path of the model's float32 ``.tflite`` (static batch ``cfg.static_batch``), converted once per workdir."""
    from prgflow.deploy.tflite import convert_tflite

    path = os.path.join(workdir(cfg), f"{model.name}.b{cfg.static_batch}.fp32.tflite")
    if not os.path.exists(path):
        convert_tflite(model.module, path, model.in_channels, batch=cfg.static_batch)
    return path


@RUNTIMES.register("tflite")
def tflite_runtime(model: LoadedModel, cfg: RuntimeConfig) -> Runner:
    from prgflow.deploy.tflite import tflite_runner

    return tflite_runner("tflite", fp32_tflite(model, cfg), cfg.threads)


@RUNTIMES.register("tflite-int8")
def tflite_int8_runtime(model: LoadedModel, cfg: RuntimeConfig) -> Runner:
    """Full int8 (prgflow.deploy.tflite; optional extra prgflow[tflite]), calibrated as ``ort-int8``."""
    from prgflow.deploy.quantize import QuantConfig, calibration_batches
    from prgflow.deploy.tflite import quantize_tflite_int8, tflite_runner

    path = os.path.join(workdir(cfg), f"{model.name}.b{cfg.static_batch}.int8.tflite")
    if not os.path.exists(path):
        qcfg = QuantConfig(source=cfg.calibration, gamma=model.gamma, n_pairs=cfg.calibration_pairs)
        quantize_tflite_int8(fp32_tflite(model, cfg), path, calibration_batches(model.in_channels, qcfg))
    runner = tflite_runner("tflite-int8", path, cfg.threads)
    return dataclasses.replace(runner, notes=f"{runner.notes}, ai-edge-quantizer a8w8")
