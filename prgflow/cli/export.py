"""``prgflow export MODEL --format onnx|onnx-int8|tflite|tflite-int8``.

Output files: ``--out`` (default ``MODEL.<format suffix>`` here) and, for the int8
formats, the float32 graph they are quantised from beside it (``NAME.fp32.onnx``
/ ``NAME.fp32.tflite``).  An existing file of that name is replaced, atomically:
the new graph is written beside it and renamed over it only once it passed its
parity check, so a failed export leaves the old file as it was.  Every option
and output path is checked before the model is loaded.
"""

from __future__ import annotations

import argparse
import os

from prgflow.cli.options import STDOUT, add_json_option, check_outputs, nonneg_int, positive_int, write_json_result
from prgflow.errors import InputError, PRGFlowError

FORMATS = ("onnx", "onnx-int8", "tflite", "tflite-int8")
SUFFIXES = {"onnx": ".onnx", "onnx-int8": ".int8.onnx", "tflite": ".tflite", "tflite-int8": ".int8.tflite"}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="export a network to ONNX / int8 ONNX / TFLite, with parity and accuracy checks")
    p.add_argument("model", help="pretrained name, checkpoint path, registered architecture, or ARCH:SIZE:WARPS (random weights)")
    p.add_argument("--format", choices=FORMATS, default="onnx")
    p.add_argument("--out", default="", help="output file (default: MODEL.<format> in the current folder); "
                                             "an existing file is replaced atomically once the new one passed its checks")
    p.add_argument("--static-batch", type=nonneg_int, default=0, help="fixed batch size (default: dynamic for ONNX, 1 for TFLite)")
    p.add_argument("--opset", type=positive_int, default=17, help="ONNX opset (>= 16: GridSample; default 17)")
    p.add_argument("--warp", choices=("separable", "gridsample"), default="separable", help="how the warp between blocks is written")
    p.add_argument("--quant-format", choices=("qdq", "qoperator"), default="qdq")
    p.add_argument("--calibration", default="embedded:train+procedural", help="image source of the calibration pairs")
    p.add_argument("--calibration-pairs", type=positive_int, default=256, help="int8 calibration pairs (default 256)")
    p.add_argument("--calibration-gamma", choices=("gamma1", "gamma2"), default="",
                   help="warp range of the calibration pairs (default: the one the model was trained on)")
    p.add_argument("--float-head", action="store_true",
                   help="onnx-int8: keep each block's regression output layer (fc2) in float32")
    p.add_argument("--calibration-method", choices=("minmax", "entropy", "percentile"), default="minmax",
                   help="how ONNX Runtime sets each activation's int8 range")
    p.add_argument("--accuracy-pairs", type=nonneg_int, default=1000, help="pairs per frozen set for the int8 accuracy change (0: skip)")
    p.add_argument("--accuracy-runtime", choices=("onnxruntime", "openvino"), default="onnxruntime",
                   help="runtime that runs both graphs for the accuracy change (openvino: the optional extra)")
    p.add_argument("--edgetpu", action="store_true", help="list the operators an Edge TPU would not run")
    p.add_argument("--tensor-report", default="", metavar="CSV",
                   help="tflite-int8: every operator's int8 output against float32 on one training-distribution pair (not a calibration one), as CSV")
    add_json_option(p, "the files written and the parity, accuracy-change and Edge TPU figures")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from prgflow.deploy.edgetpu import report_from_onnx, report_from_tflite
    from prgflow.estimators.deploy_model import load_model
    from prgflow.deploy.onnx_export import ExportConfig, export_onnx

    check_options(args)
    model = load_model(args.model)
    ext = SUFFIXES[args.format]
    out = args.out or f"{model.name}{ext}"
    fp32 = fp32_path(out, args.format)
    check_output_paths(args, out, fp32)
    if not model.pretrained:
        print(f"note: {model.name} has random weights (speed and format checks only; accuracy figures are meaningless)")
    # what --json holds; each step below adds what it wrote and measured
    result = {"model": model.name, "pretrained": model.pretrained, "format": args.format, "out": out, "files": [fp32]}
    if args.format.startswith("onnx"):
        # the Edge TPU compiles TFLite, which keeps graph.py's graph: analyse that one, not the lean ONNX graph
        cfg = ExportConfig(opset=args.opset, dynamic_batch=args.static_batch == 0, batch=args.static_batch or 1, warp=args.warp,
                           lean=not args.edgetpu)
        rep = export_onnx(model.module, fp32, model.in_channels, cfg)
        print(f"wrote {fp32}: opset {rep.opset}, {'dynamic' if rep.dynamic_batch else 'static'} batch, "
              f"parity vs PyTorch {rep.parity_max_abs:.1e}")
        result.update(opset=rep.opset, dynamic_batch=rep.dynamic_batch, parity_max_abs=rep.parity_max_abs)
        final = fp32
        if args.format == "onnx-int8":
            final = _int8_onnx(args, model, fp32, out, result)
        if args.edgetpu:
            result["edgetpu"] = _print_edgetpu(report_from_onnx(model.name, final))
        write_json_result(args.json, result)
        return 0
    from prgflow.deploy.tflite import convert_tflite, io_types, quantize_tflite_int8, tflite_ops, tflite_runner

    convert_tflite(model.module, fp32, model.in_channels, batch=args.static_batch or 1, warp=args.warp)
    print(f"wrote {fp32} (float32, static batch {args.static_batch or 1})")
    result.update(static_batch=args.static_batch or 1)
    final = fp32
    if args.format == "tflite-int8":
        from prgflow.deploy.quantize import calibration_batches

        final = quantize_tflite_int8(fp32, out, calibration_batches(model.in_channels, _quant_config(args, model)))
        print(f"wrote {final} (int8 weights and activations; graph input {io_types(final)[0]}, output {io_types(final)[1]})")
        result["files"].append(final)
        result.update(input_type=io_types(final)[0], output_type=io_types(final)[1])
        if args.tensor_report:
            result["tensor_report"] = _write_tensor_report(args.tensor_report, fp32, final, model, args)
            result["files"].append(args.tensor_report)
        if args.accuracy_pairs > 0:
            runners = [tflite_runner(n, p, os.cpu_count() or 1) for n, p in (("fp32", fp32), ("int8", final))]
            result["accuracy_runtime"] = "litert"
            result["accuracy_change"] = _print_accuracy_change(runners, model, args.accuracy_pairs, "the LiteRT interpreter")
    if args.edgetpu:
        from prgflow.deploy.tflite import float32_ops

        result["edgetpu"] = _print_edgetpu(report_from_tflite(model.name, tflite_ops(final), io_types(final), float32_ops(final)))
    write_json_result(args.json, result)
    return 0


def check_options(args: argparse.Namespace) -> None:
    """Everything that can be checked before the model is loaded: numbers, combinations, converters, paths."""
    from prgflow.deploy.onnx_export import MIN_OPSET, max_opset

    if args.format.startswith("onnx") and not MIN_OPSET <= args.opset <= max_opset():
        raise InputError(f"--opset {args.opset}: use {MIN_OPSET}-{max_opset()} (ONNX has no GridSample, the warp between "
                         f"blocks, before {MIN_OPSET}; the installed exporter writes up to {max_opset()})")
    if args.tensor_report and args.format != "tflite-int8":
        raise InputError(f"--tensor-report applies to --format tflite-int8 only, not {args.format}")
    if args.float_head and args.format != "onnx-int8":
        raise InputError(f"--float-head applies to --format onnx-int8 only, not {args.format}")
    if args.format.startswith("tflite"):
        from prgflow.deploy.tflite import _require as require_tflite

        require_tflite()  # the optional converter is missing: say so now, not after the model is loaded
    if args.out:
        want = ".onnx" if args.format.startswith("onnx") else ".tflite"
        if not args.out.endswith(want):
            raise InputError(f"--out {args.out}: --format {args.format} writes a {want} file; name it e.g. "
                             f"model{SUFFIXES[args.format]}")
    check_outputs(args, files=("out", "tensor_report", "json"))
    if args.format.endswith("-int8"):  # a bad --calibration must not cost the float32 export first
        from prgflow.data.sources import build_source

        try:
            build_source(args.calibration)
        except PRGFlowError as err:
            raise InputError(f"--calibration {args.calibration}: {err}") from None


def fp32_path(out: str, fmt: str) -> str:
    """The float32 graph an int8 format is quantised from, beside ``out`` (``out`` itself for the float formats)."""
    if fmt in ("onnx", "tflite"):
        return out
    ext = SUFFIXES[fmt]  # ".int8.onnx" / ".int8.tflite"
    plain = ext.removeprefix(".int8")
    base = out[: -len(ext)] if out.endswith(ext) else out.removesuffix(plain)
    return f"{base}.fp32{plain}"


def check_output_paths(args: argparse.Namespace, out: str, fp32: str) -> None:
    """Every file the export writes can be written, and none of them is the model it reads."""
    from prgflow.io_utils import ensure_writable_file

    for path in dict.fromkeys((out, fp32)):
        ensure_writable_file(path, "--out")
        if os.path.exists(args.model) and os.path.exists(path) and os.path.samefile(args.model, path):
            raise InputError(f"--out {out}: would write over the model {args.model} it exports; choose another --out")
    graphs = {os.path.realpath(out), os.path.realpath(fp32)}
    if args.tensor_report and os.path.realpath(args.tensor_report) in graphs:
        raise InputError(f"--tensor-report {args.tensor_report}: is also an exported graph; give the report its own file")
    if args.json and args.json != STDOUT and os.path.realpath(args.json) in graphs:
        raise InputError(f"--json {args.json}: is also an exported graph; give the JSON its own file")


def _write_tensor_report(path: str, fp32: str, int8: str, model, args: argparse.Namespace) -> dict:
    """Write the per-operator CSV; its path, size and worst relative error (for ``--json``)."""
    import dataclasses

    from prgflow.deploy.quantize import calibration_batches
    from prgflow.deploy.tflite import compare_tensors
    from prgflow.io_utils import write_text_atomic

    one_pair = dataclasses.replace(_quant_config(args, model), n_pairs=1, batch=1, seed=12345)  # not a calibration pair
    rows = compare_tensors(fp32, int8, calibration_batches(model.in_channels, one_pair)[0][:1])
    lines = ["op,tensor,dtype,scale,fp32_max_abs,max_abs_error"]
    lines += [f'{r["op"]},"{r["tensor"]}",{r["dtype"]},{r["scale"]:.6g},{r["fp32_max_abs"]:.6g},{r["max_abs_error"]:.6g}' for r in rows]
    write_text_atomic(path, "\n".join(lines) + "\n")
    worst = max(rows, key=lambda r: r["max_abs_error"] / (r["fp32_max_abs"] + 1e-12), default=None)
    worst_rel = worst["max_abs_error"] / (worst["fp32_max_abs"] + 1e-12) if worst else None
    print(f"wrote {path}: {len(rows)} operators" + (f"; largest relative error {worst_rel:.2f} "
                                                     f"at {worst['op']} {worst['tensor']}" if worst else ""))
    return {"path": path, "operators": len(rows), "largest_relative_error": worst_rel,
            "largest_at": {"op": worst["op"], "tensor": worst["tensor"]} if worst else None}


def _int8_onnx(args: argparse.Namespace, model, fp32: str, out: str, result: dict) -> str:
    """Quantise ``fp32`` into ``out`` (and measure the accuracy change); what it did goes into ``result``."""
    from prgflow.deploy.quantize import quantize_model
    from prgflow.deploy.runtimes import RuntimeConfig, ort_runner

    qc = _quant_config(args, model)
    quantize_model(fp32, model.in_channels, qc, out)
    print(f"wrote {out}: {qc.describe()}")
    result["files"].append(out)
    result["quantization"] = qc.describe()
    if args.accuracy_pairs > 0:
        rc = RuntimeConfig(threads=os.cpu_count() or 1)
        if args.accuracy_runtime == "openvino":
            from prgflow.deploy.openvino_runtime import openvino_runner_fn
            from prgflow.deploy.runtimes import Runner

            runners = [Runner(n, openvino_runner_fn(p, rc.threads)[0], p) for n, p in (("fp32", fp32), ("int8", out))]
        else:
            runners = [ort_runner("fp32", fp32, rc, ""), ort_runner("int8", out, rc, "")]
        result["accuracy_runtime"] = args.accuracy_runtime
        result["accuracy_change"] = _print_accuracy_change(runners, model, args.accuracy_pairs, args.accuracy_runtime)
    return out


def _print_accuracy_change(runners, model, pairs: int, runtime: str) -> list[dict]:
    from prgflow.deploy.quantize import accuracy_change

    rows = accuracy_change(*runners, model.in_channels, pairs)
    print(f"accuracy change on the frozen sets, both graphs run by {runtime}:")
    print(f"{'set':14} {'fp32 Es':>8} {'int8 Es':>8} {'dEs':>6} {'fp32 Et':>8} {'int8 Et':>8} {'dEt':>6}  (median, paper px)")
    for r in rows:
        print(f"{r['set']:14} {r['fp32_e_scale']:8.2f} {r['int8_e_scale']:8.2f} {r['delta_e_scale']:+6.2f} "
              f"{r['fp32_e_trans']:8.2f} {r['int8_e_trans']:8.2f} {r['delta_e_trans']:+6.2f}")
    return rows


def _quant_config(args: argparse.Namespace, model):
    from prgflow.deploy.quantize import QuantConfig

    return QuantConfig(quant_format=args.quant_format, source=args.calibration, gamma=args.calibration_gamma or model.gamma,
                       n_pairs=args.calibration_pairs, calibrate_method=args.calibration_method,
                       float_head=args.float_head)


def _print_edgetpu(rep) -> dict:
    doc = {"source": rep.source, "fully_mappable": rep.fully_mappable, "unsupported": rep.unsupported, "notes": list(rep.notes)}
    if rep.fully_mappable:
        print(f"Edge TPU ({rep.source}): every operator is on the supported list")
        return doc
    ops = ", ".join(f"{k} x{v}" for k, v in rep.unsupported.items()) or "none"
    print(f"Edge TPU ({rep.source}): not supported: {ops}")
    for n in rep.notes:
        print(f"  also: {n}")
    return doc
