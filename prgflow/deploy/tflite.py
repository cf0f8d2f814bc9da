"""TFLite export (optional extra ``tflite``: litert-torch, ai-edge-litert, ai-edge-quantizer).

float32: ``litert_torch.convert`` of the deployment graph (static batch).
int8: ai-edge-quantizer's static ``a8w8`` recipe (every op it can quantise, int8
graph input and output as the Edge TPU compiler wants: :func:`io_types`),
calibrated on training pairs with the range of every pair (:func:`global_min_max`).
Its accuracy is measured, not assumed: ``prgflow export MODEL --format tflite-int8``
prints the change on the frozen sets (docs/deployment.md).

Convention: as :mod:`prgflow.deploy.runtimes` (``x`` float32 ``[B, 2C, 128, 128]``
in [0, 1] -> ``[B, 3]`` crop-normalised ``[s, tx, ty]``).
"""

from __future__ import annotations

import logging
import os

import numpy as np
import torch
from torch import nn

from prgflow import optional
from prgflow.deploy.onnx_export import ExportConfig, deploy_module, example_input
from prgflow.errors import DeployError
from prgflow.io_utils import atomic_path

log = logging.getLogger(__name__)

_CONVERTER = ("litert_torch", "ai_edge_litert")


def available() -> bool:
    """Whether the TFLite converter and interpreter (extra ``prgflow[tflite]``) are installed."""
    return all(optional.available(m) for m in _CONVERTER)


def _require(modules: tuple[str, ...] = _CONVERTER) -> None:
    for module in modules:
        optional.require(module, "TFLite export and inference", DeployError)


def convert_tflite(net: nn.Module, path: str, in_channels: int, batch: int = 1, warp: str = "separable") -> str:
    """float32 ``.tflite`` of the deployment graph with a static batch of ``batch``."""
    _require()
    import litert_torch

    module = deploy_module(net, warp)
    x = example_input(in_channels, batch)
    try:
        edge = litert_torch.convert(module, (x,))
    except Exception as err:  # the converter's own failure, reported in our terms
        raise DeployError(f"litert-torch could not convert the model: {type(err).__name__}: {err}") from None
    with atomic_path(path) as tmp:  # renamed over ``path`` only after the parity check passed
        edge.export(tmp)
        with torch.no_grad():
            ref = module(x).numpy()
        got = tflite_runner("check", tmp, threads=1)(x.numpy())
        err = float(np.abs(got - ref).max())
        if err > ExportConfig.parity_atol:  # the ONNX export's tolerance and its reason (prgflow.deploy.onnx_export)
            raise DeployError(f"TFLite and PyTorch differ by {err:.2e} (> {ExportConfig.parity_atol:.0e}); the conversion is wrong")
    log.info("converted %s (parity %.2e)", path, err)
    return path


def global_min_max(old: dict, new: dict) -> dict:
    """Calibration update: the range of every sample seen so far.

    ai-edge-quantizer's default update is a moving average (0.95) of each sample's
    min and max. Calibrated one pair at a time (the file's static batch of 1), a
    tensor that holds one number per pair (a block's shift, the composed warp) then
    gets about the *mean* of that number as its range, not its spread: the int8
    estimate collapsed to the identity's error (docs/deployment.md).
    """
    return {"min": np.minimum(old["min"], new["min"]), "max": np.maximum(old["max"], new["max"])}


def quantize_tflite_int8(fp32_path: str, out_path: str, batches: list[np.ndarray]) -> str:
    """Static int8 (a8w8) with ai-edge-quantizer, calibrated on ``batches`` with :func:`global_min_max`.

    The file keeps the fp32 file's static batch.
    """
    _require((*_CONVERTER, "ai_edge_quantizer"))
    from ai_edge_litert.interpreter import Interpreter
    from ai_edge_quantizer import calibrator, quantizer, recipe, recipe_manager

    quant_recipe = recipe.static_wi8_ai8()
    interp = Interpreter(fp32_path)
    sig = interp.get_signature_list()
    key = next(iter(sig))
    input_name = sig[key]["inputs"][0]
    b = int(interp.get_input_details()[0]["shape"][0])
    samples = [{input_name: x[i:i + b]} for x in batches for i in range(0, len(x) - b + 1, b)]
    if not samples:
        raise DeployError(f"no calibration batch holds the file's static batch of {b} pairs")
    manager = recipe_manager.RecipeManager()
    manager.load_quantization_recipe(quant_recipe)
    calib = calibrator.Calibrator(fp32_path, num_threads=os.cpu_count() or 1, qsv_update_func=global_min_max)
    calib.calibrate({key: samples}, manager)
    q = quantizer.Quantizer(fp32_path)
    q.load_quantization_recipe(quant_recipe)
    with atomic_path(out_path) as tmp:  # an existing file is replaced only by a complete one
        q.quantize(calib.get_model_qsvs()).export_model(tmp, overwrite=True)
    return out_path


def tflite_runner(name: str, path: str, threads: int):
    """A :class:`~prgflow.deploy.runner.Runner` over the LiteRT interpreter (loops over its static batch)."""
    _require()
    from ai_edge_litert.interpreter import Interpreter

    from prgflow.deploy.runner import Runner, in_static_batches

    try:
        interp = Interpreter(path, num_threads=threads)
        interp.allocate_tensors()
    except (RuntimeError, ValueError) as err:  # a kernel's own check, reported in our terms
        raise DeployError(f"the LiteRT interpreter cannot load {path}: {err}") from None
    inp, out = interp.get_input_details()[0], interp.get_output_details()[0]
    b = int(inp["shape"][0])

    def run(chunk: np.ndarray) -> np.ndarray:
        interp.set_tensor(inp["index"], _to_input(chunk, inp))
        interp.invoke()
        return _from_output(interp.get_tensor(out["index"]), out)

    return Runner(name, in_static_batches(run, b), path, f"ai-edge-litert interpreter, static batch {b}")


def _to_input(x: np.ndarray, detail: dict) -> np.ndarray:
    if detail["dtype"] == np.float32:
        return x
    scale, zero = detail["quantization"]
    info = np.iinfo(detail["dtype"])
    return np.clip(np.round(x / scale + zero), info.min, info.max).astype(detail["dtype"])


def _from_output(y: np.ndarray, detail: dict) -> np.ndarray:
    if detail["dtype"] == np.float32:
        return y
    scale, zero = detail["quantization"]
    return (y.astype(np.float64) - zero) * scale


def io_types(path: str) -> tuple[str, str]:
    """Element types of the graph's first input and output (``"int8"``, ``"float32"`` ...)."""
    _require()
    from ai_edge_litert.interpreter import Interpreter

    interp = Interpreter(path)
    return tuple(np.dtype(d[0]["dtype"]).name for d in (interp.get_input_details(), interp.get_output_details()))


def compare_tensors(fp32_path: str, int8_path: str, x: np.ndarray) -> list[dict]:
    """Every operator's output in the int8 file against the same tensor of the fp32 file, on one input.

    ``x``: one static batch, float32 ``[B, 2C, 128, 128]`` in [0, 1]. Rows in the
    int8 file's execution order: ``op``, ``tensor`` (the converter's name, shared by
    both files), ``dtype``, ``scale`` (0 for float), ``fp32_max_abs`` and
    ``max_abs_error`` (the int8 value dequantised). The first row whose error is
    large against its values is where the quantised graph goes wrong
    (docs/deployment.md found the calibration and the warp this way). Operators
    the quantiser added (QUANTIZE, DEQUANTIZE) have no fp32 twin and are left out.
    """
    _require()
    from ai_edge_litert.interpreter import Interpreter

    def run(path: str) -> tuple[Interpreter, dict[str, np.ndarray]]:
        interp = Interpreter(path, experimental_preserve_all_tensors=True)
        interp.allocate_tensors()
        detail = interp.get_input_details()[0]
        interp.set_tensor(detail["index"], _to_input(x, detail))
        interp.invoke()
        values = {}
        for t in interp.get_tensor_details():
            try:
                v = interp.get_tensor(t["index"])
            except ValueError:  # a tensor the interpreter did not keep (weights are kept, scratch is not)
                continue
            values[t["name"]] = _from_output(np.asarray(v), t) if t["quantization"][0] else np.asarray(v, np.float64)
        return interp, values

    _, ref = run(fp32_path)
    q_interp, got = run(int8_path)
    tensors = {t["index"]: t for t in q_interp.get_tensor_details()}
    rows = []
    for op in q_interp._get_ops_details():
        for i in op["outputs"]:
            t = tensors.get(i)
            if t is None or t["name"] not in ref or t["name"] not in got or ref[t["name"]].shape != got[t["name"]].shape:
                continue
            a, b = ref[t["name"]].astype(np.float64), got[t["name"]]
            rows.append(dict(op=op["op_name"], tensor=t["name"], dtype=np.dtype(t["dtype"]).name,
                             scale=float(t["quantization"][0]), fp32_max_abs=float(np.abs(a).max()),
                             max_abs_error=float(np.abs(a - b).max())))
    return rows


def op_output_types(path: str) -> dict[str, set[str]]:
    """Builtin operator name -> element types of its outputs, over a ``.tflite`` file."""
    _require()
    from ai_edge_litert.interpreter import Interpreter

    interp = Interpreter(path)
    dtypes = {t["index"]: np.dtype(t["dtype"]).name for t in interp.get_tensor_details()}
    out: dict[str, set[str]] = {}
    for op in interp._get_ops_details():
        out.setdefault(op["op_name"], set()).update(dtypes[i] for i in op["outputs"] if i in dtypes)
    return out


def float32_ops(path: str) -> tuple[str, ...]:
    """Operators a quantised file still runs in float32 (the DEQUANTIZE/QUANTIZE pairs around them not counted)."""
    return tuple(sorted(op for op, types in op_output_types(path).items()
                        if "float32" in types and op not in ("DEQUANTIZE", "QUANTIZE")))


def tflite_ops(path: str) -> list[str]:
    """Builtin operator names of a ``.tflite`` file, one entry per operator (sorted)."""
    _require()
    from ai_edge_litert.interpreter import Interpreter

    return sorted(d["op_name"] for d in Interpreter(path)._get_ops_details())
