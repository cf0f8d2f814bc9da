"""Export a network to ONNX, int8 ONNX, TFLite or int8 TFLite and check what was written: the work of ``prgflow export``.

:func:`export_model` takes a loaded network and :class:`ExportOptions` and
returns an :class:`ExportResult` (no printing; :mod:`prgflow.cli.export` prints
it and writes its ``--json``).

Conventions:

- Files: ``options.out`` (default ``NAME`` + the format's suffix, :data:`SUFFIXES`,
  in the current folder) and, for the int8 formats, the float32 graph they are
  quantised from beside it (:func:`fp32_path`); ``tflite-int8`` may add the
  per-operator CSV (``options.tensor_report``).  Each graph is written beside its
  path and renamed over it only once it passed its check, so a failed export
  leaves an older file as it was.  ``ExportResult.files`` lists them in order.
- Steps, in this order, each optional but the first: ``float32`` (the float
  graph and its parity against PyTorch), ``int8``, ``tensor_report``,
  ``accuracy`` (the int8 change on the frozen sets), ``edgetpu`` (what an Edge
  TPU would not run); ``on_step(step, result)`` is called after each, with the
  result so far, so a caller can show progress as it happens.
- The accuracy change needs the frozen-set evaluation, which sits above this
  layer: the caller hands it in as ``accuracy(fp32_runner, int8_runner,
  in_channels, pairs) -> rows`` (:func:`prgflow.evaluation.runtime_accuracy.accuracy_change`).
- Option values and output paths are the caller's to check before the model is
  loaded (``prgflow export`` does so); this module checks nothing twice.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from prgflow.deploy.edgetpu import EdgeTPUReport, report_from_onnx, report_from_tflite
from prgflow.deploy.quantize import QuantConfig, calibration_batches, quantize_model
from prgflow.deploy.runner import Runner, RuntimeConfig, ort_runner

if TYPE_CHECKING:
    from prgflow.deploy.loading import LoadedModel  # PyTorch: the export functions import it when they run

FORMATS = ("onnx", "onnx-int8", "tflite", "tflite-int8")
SUFFIXES = {"onnx": ".onnx", "onnx-int8": ".int8.onnx", "tflite": ".tflite", "tflite-int8": ".int8.tflite"}
STEPS = ("float32", "int8", "tensor_report", "accuracy", "edgetpu")
LITERT = "litert"  # the accuracy runtime of the TFLite formats (their own interpreter)

AccuracyChange = Callable[[Runner, Runner, int, int], list[dict]]


@dataclass(frozen=True)
class ExportOptions:
    """What to export and how; the defaults are ``prgflow export``'s."""

    format: str = "onnx"  # one of FORMATS
    out: str = ""  # the final file; "" = NAME + SUFFIXES[format] in the current folder
    static_batch: int = 0  # fixed batch size; 0 = dynamic for ONNX, 1 for TFLite
    opset: int = 17  # ONNX opset (>= 16: GridSample)
    warp: str = "separable"  # how the warp between blocks is written: "separable" or "gridsample"
    quant_format: str = "qdq"  # int8 ONNX: "qdq" or "qoperator"
    calibration: str = "embedded:train+procedural"  # image source of the calibration pairs
    calibration_pairs: int = 256
    calibration_gamma: str = ""  # warp range of the calibration pairs; "" = the one the model was trained on
    calibration_method: str = "minmax"  # how ONNX Runtime sets each activation's int8 range
    float_head: bool = False  # int8 ONNX: keep each block's regression output layer (fc2) in float32
    accuracy_pairs: int = 1000  # pairs per frozen set for the int8 accuracy change (0: skip it)
    accuracy_runtime: str = "onnxruntime"  # int8 ONNX: "onnxruntime" or "openvino" runs both graphs
    edgetpu: bool = False  # list the operators an Edge TPU would not run
    tensor_report: str = ""  # tflite-int8: CSV of every operator's int8 output against float32 ("" = none)

    def paths(self, model_name: str) -> tuple[str, str]:
        """``(final file, float32 graph)`` of a model called ``model_name`` (the same file for the float formats)."""
        out = self.out or f"{model_name}{SUFFIXES[self.format]}"
        return out, fp32_path(out, self.format)

    def quant_config(self, model_gamma: str | tuple[float, float, float]) -> QuantConfig:
        """The int8 calibration of a model trained on the warp range ``model_gamma``."""
        return QuantConfig(quant_format=self.quant_format, source=self.calibration,
                           gamma=self.calibration_gamma or model_gamma, n_pairs=self.calibration_pairs,
                           calibrate_method=self.calibration_method, float_head=self.float_head)


@dataclass(frozen=True)
class TensorReport:
    """The per-operator CSV of an int8 TFLite graph: where, how many operators, the worst relative error."""

    path: str
    operators: int
    largest_relative_error: float | None  # None: no operator compared
    largest_at: dict | None  # {"op", "tensor"} of the worst one

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass
class ExportResult:
    """What an export wrote and measured; a field stays None where its step did not run (``to_dict`` omits it)."""

    model: str
    pretrained: bool
    format: str
    out: str
    files: list[str]  # every file written, in order
    opset: int | None = None  # ONNX formats
    dynamic_batch: bool | None = None
    parity_max_abs: float | None = None  # max |graph - PyTorch| on the label
    static_batch: int | None = None  # TFLite formats
    quantization: str | None = None  # int8 ONNX: the calibration, described
    input_type: str | None = None  # int8 TFLite: the graph's input and output element types
    output_type: str | None = None
    tensor_report: TensorReport | None = None
    accuracy_runtime: str | None = None  # the runtime that ran both graphs for the accuracy change
    accuracy_change: list[dict] | None = None  # per frozen set: fp32 / int8 median errors and the change
    edgetpu: EdgeTPUReport | None = None

    def to_dict(self) -> dict:
        """The JSON object of ``prgflow export --json``: every field that is set, in this order."""
        doc = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is not None:
                doc[f.name] = _plain(value)
        return doc


def _plain(value: object) -> object:
    if isinstance(value, TensorReport):
        return value.to_dict()
    if isinstance(value, EdgeTPUReport):
        return edgetpu_dict(value)
    return value


def edgetpu_dict(report: EdgeTPUReport) -> dict:
    return {"source": report.source, "fully_mappable": report.fully_mappable, "unsupported": report.unsupported,
            "notes": list(report.notes)}


def fp32_path(out: str, fmt: str) -> str:
    """The float32 graph an int8 format is quantised from, beside ``out`` (``out`` itself for the float formats)."""
    if fmt in ("onnx", "tflite"):
        return out
    ext = SUFFIXES[fmt]  # ".int8.onnx" / ".int8.tflite"
    plain = ext.removeprefix(".int8")
    base = out[: -len(ext)] if out.endswith(ext) else out.removesuffix(plain)
    return f"{base}.fp32{plain}"


OnStep = Callable[[str, ExportResult], None]


def export_model(model: LoadedModel, options: ExportOptions, accuracy: AccuracyChange | None = None,
                 on_step: OnStep | None = None) -> ExportResult:
    """Export ``model`` as ``options`` say; see the module docstring for the files, the steps and ``accuracy``."""
    out, fp32 = options.paths(model.name)
    result = ExportResult(model=model.name, pretrained=model.pretrained, format=options.format, out=out, files=[fp32])
    step = on_step or _no_step
    if options.format.startswith("onnx"):
        _export_onnx(model, options, fp32, out, result, accuracy, step)
    else:
        _export_tflite(model, options, fp32, out, result, accuracy, step)
    return result


def _no_step(step: str, result: ExportResult) -> None:
    pass


def _export_onnx(model: LoadedModel, options: ExportOptions, fp32: str, out: str, result: ExportResult,
                 accuracy: AccuracyChange | None, step: OnStep) -> None:
    from prgflow.deploy.onnx_export import ExportConfig, export_onnx

    # the Edge TPU compiles TFLite, which keeps graph.py's graph: analyse that one, not the lean ONNX graph
    cfg = ExportConfig(opset=options.opset, dynamic_batch=options.static_batch == 0, batch=options.static_batch or 1,
                       warp=options.warp, lean=not options.edgetpu)
    rep = export_onnx(model.module, fp32, model.in_channels, cfg)
    result.opset, result.dynamic_batch, result.parity_max_abs = rep.opset, rep.dynamic_batch, rep.parity_max_abs
    step("float32", result)
    final = fp32
    if options.format == "onnx-int8":
        final = _quantize_onnx(model, options, fp32, out, result, step)
        if options.accuracy_pairs > 0 and accuracy is not None:
            runners = _onnx_runners(options.accuracy_runtime, fp32, out)
            _accuracy_step(runners, model, options.accuracy_pairs, options.accuracy_runtime, result, accuracy, step)
    if options.edgetpu:
        result.edgetpu = report_from_onnx(model.name, final)
        step("edgetpu", result)


def _quantize_onnx(model: LoadedModel, options: ExportOptions, fp32: str, out: str, result: ExportResult,
                   step: OnStep) -> str:
    qc = options.quant_config(model.gamma)
    quantize_model(fp32, model.in_channels, qc, out)
    result.files.append(out)
    result.quantization = qc.describe()
    step("int8", result)
    return out


def _onnx_runners(runtime: str, fp32: str, int8: str) -> tuple[Runner, Runner]:
    """The two graphs under ``runtime`` ("onnxruntime" or "openvino"), every core each."""
    rc = RuntimeConfig(threads=os.cpu_count() or 1)
    if runtime == "openvino":
        from prgflow.deploy.openvino_runtime import openvino_runner_fn

        return (Runner("fp32", openvino_runner_fn(fp32, rc.threads)[0], fp32),
                Runner("int8", openvino_runner_fn(int8, rc.threads)[0], int8))
    return ort_runner("fp32", fp32, rc, ""), ort_runner("int8", int8, rc, "")


def _accuracy_step(runners: tuple[Runner, Runner], model: LoadedModel, pairs: int, runtime: str,
                   result: ExportResult, accuracy: AccuracyChange, step: OnStep) -> None:
    result.accuracy_runtime = runtime
    result.accuracy_change = accuracy(*runners, model.in_channels, pairs)
    step("accuracy", result)


def _export_tflite(model: LoadedModel, options: ExportOptions, fp32: str, out: str, result: ExportResult,
                   accuracy: AccuracyChange | None, step: OnStep) -> None:
    from prgflow.deploy.tflite import convert_tflite

    batch = options.static_batch or 1
    convert_tflite(model.module, fp32, model.in_channels, batch=batch, warp=options.warp)
    result.static_batch = batch
    step("float32", result)
    final = fp32
    if options.format == "tflite-int8":
        final = _quantize_tflite(model, options, fp32, out, result, step)
        if options.tensor_report:
            result.tensor_report = write_tensor_report(options.tensor_report, fp32, final, model.in_channels,
                                                       options.quant_config(model.gamma))
            result.files.append(options.tensor_report)
            step("tensor_report", result)
        if options.accuracy_pairs > 0 and accuracy is not None:
            runners = _tflite_runners(fp32, final)
            _accuracy_step(runners, model, options.accuracy_pairs, LITERT, result, accuracy, step)
    if options.edgetpu:
        result.edgetpu = _tflite_edgetpu(model.name, final)
        step("edgetpu", result)


def _quantize_tflite(model: LoadedModel, options: ExportOptions, fp32: str, out: str, result: ExportResult,
                     step: OnStep) -> str:
    from prgflow.deploy.tflite import io_types, quantize_tflite_int8

    final = quantize_tflite_int8(fp32, out, calibration_batches(model.in_channels, options.quant_config(model.gamma)))
    result.files.append(final)
    result.input_type, result.output_type = io_types(final)
    step("int8", result)
    return final


def _tflite_runners(fp32: str, int8: str) -> tuple[Runner, Runner]:
    from prgflow.deploy.tflite import tflite_runner

    threads = os.cpu_count() or 1
    return tflite_runner("fp32", fp32, threads), tflite_runner("int8", int8, threads)


def _tflite_edgetpu(model_name: str, path: str) -> EdgeTPUReport:
    from prgflow.deploy.tflite import float32_ops, io_types, tflite_ops

    return report_from_tflite(model_name, tflite_ops(path), io_types(path), float32_ops(path))


def write_tensor_report(path: str, fp32: str, int8: str, in_channels: int, calibration: QuantConfig) -> TensorReport:
    """Write the per-operator CSV of ``int8`` against ``fp32`` on one training pair that is not a calibration one."""
    from prgflow.deploy.tflite import compare_tensors
    from prgflow.io_utils import write_text_atomic

    one_pair = dataclasses.replace(calibration, n_pairs=1, batch=1, seed=12345)  # not a calibration pair
    rows = compare_tensors(fp32, int8, calibration_batches(in_channels, one_pair)[0][:1])
    lines = ["op,tensor,dtype,scale,fp32_max_abs,max_abs_error"]
    lines += [f'{r["op"]},"{r["tensor"]}",{r["dtype"]},{r["scale"]:.6g},{r["fp32_max_abs"]:.6g},{r["max_abs_error"]:.6g}'
              for r in rows]
    write_text_atomic(path, "\n".join(lines) + "\n")
    worst = max(rows, key=_relative_error, default=None)
    return TensorReport(path=path, operators=len(rows), largest_relative_error=_relative_error(worst) if worst else None,
                        largest_at={"op": worst["op"], "tensor": worst["tensor"]} if worst else None)


def _relative_error(row: dict) -> float:
    return row["max_abs_error"] / (row["fp32_max_abs"] + 1e-12)
