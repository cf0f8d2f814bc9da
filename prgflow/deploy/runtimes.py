"""A registry of inference runtimes: ``RUNTIMES.get(name)(model, cfg) -> Runner``.

A :class:`~prgflow.deploy.runner.Runner` is a callable ``runner(x) -> h`` (the
convention is written in :mod:`prgflow.deploy.runner`).  The module imports no
torch: the registry's names are listed without it, and only the ``torch``
runtime and the exports (which need the network) load it.
"""

from __future__ import annotations

import dataclasses
import os
from typing import TYPE_CHECKING, Callable

import numpy as np

from prgflow.deploy.runner import RuntimeConfig, Runner, ort_runner, workdir
from prgflow.errors import DeployError
from prgflow.optional import require
from prgflow.registry import Registry

if TYPE_CHECKING:
    from prgflow.deploy.loading import LoadedModel


RUNTIMES: Registry[Callable[[LoadedModel, RuntimeConfig], Runner]] = Registry("runtime")


@RUNTIMES.register("torch")
def torch_runtime(model: LoadedModel, cfg: RuntimeConfig) -> Runner:
    """PyTorch eager, fp32, ``torch.inference_mode``; threads set process-wide."""
    import torch

    from prgflow.deploy.loading import FinalPrediction

    torch.set_num_threads(cfg.threads)
    net = FinalPrediction(model.module).eval()

    def run(x: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            return net(torch.from_numpy(x)).numpy().astype(np.float64)

    return Runner("torch", run, notes=f"torch {torch.__version__}, eager fp32")


def fp32_onnx(model: LoadedModel, cfg: RuntimeConfig, warp: str = "separable") -> str:
    from prgflow.deploy.onnx_export import ExportConfig, export_onnx

    path = os.path.join(workdir(cfg), f"{model.file_stem()}.fp32.{warp}.onnx")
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


@RUNTIMES.register("ort-fp32-nchwc")
def ort_fp32_nchwc(model: LoadedModel, cfg: RuntimeConfig) -> Runner:
    """The lean graph with its convolutions' channels zero-padded to this CPU's blocked layout
    (:mod:`prgflow.deploy.channel_padding`): the same outputs, ONNX Runtime's NCHWc kernels for every layer."""
    ort = require("onnxruntime", "the ort-fp32-nchwc runtime", DeployError)
    require("onnx", "the ort-fp32-nchwc runtime", DeployError)
    from prgflow.deploy.channel_padding import nchwc_block, pad_onnx_file
    from prgflow.deploy.speed import cpu_flags

    block, src = nchwc_block(cpu_flags()), fp32_onnx(model, cfg)
    if not block:
        return ort_runner("ort-fp32-nchwc", src, cfg, f"onnxruntime {ort.__version__}, fp32, lean graph (no NCHWc "
                                                       "block on this CPU: nothing padded)")
    path = os.path.join(workdir(cfg), f"{model.file_stem()}.fp32.nchwc{block}.onnx")
    padded = pad_onnx_file(src, path, block) if not os.path.exists(path) else None
    count = "" if padded is None else f", {padded} convolutions widened"
    return ort_runner("ort-fp32-nchwc", path, cfg,
                      f"onnxruntime {ort.__version__}, fp32, lean graph, channels padded to multiples of {block}{count}")


def int8_onnx(model: LoadedModel, cfg: RuntimeConfig, name: str = "ort-int8", **qcfg_kwargs) -> tuple[str, str]:
    """``(path, description)`` of the model quantised by ONNX Runtime (QDQ unless ``quant_format`` says otherwise)."""
    from prgflow.deploy.quantize import QuantConfig, quantize_model

    qcfg = QuantConfig(source=cfg.calibration, gamma=model.gamma, n_pairs=cfg.calibration_pairs,
                       **({"quant_format": "qdq"} | qcfg_kwargs))
    path = os.path.join(workdir(cfg), f"{model.file_stem()}.{name}.onnx")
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

    path = os.path.join(workdir(cfg), f"{model.file_stem()}.b{cfg.static_batch}.fp32.tflite")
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

    path = os.path.join(workdir(cfg), f"{model.file_stem()}.b{cfg.static_batch}.int8.tflite")
    if not os.path.exists(path):
        qcfg = QuantConfig(source=cfg.calibration, gamma=model.gamma, n_pairs=cfg.calibration_pairs)
        quantize_tflite_int8(fp32_tflite(model, cfg), path, calibration_batches(model.in_channels, qcfg))
    runner = tflite_runner("tflite-int8", path, cfg.threads)
    return dataclasses.replace(runner, notes=f"{runner.notes}, ai-edge-quantizer a8w8")
