"""``prgflow export MODEL --format onnx|onnx-int8|tflite|tflite-int8``."""

from __future__ import annotations

import argparse
import os

FORMATS = ("onnx", "onnx-int8", "tflite", "tflite-int8")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="export a network to ONNX / int8 ONNX / TFLite, with parity and accuracy checks")
    p.add_argument("model", help="pretrained name, checkpoint path, registered architecture, or ARCH:SIZE:WARPS (random weights)")
    p.add_argument("--format", choices=FORMATS, default="onnx")
    p.add_argument("--out", default="", help="output file (default: MODEL.<format> in the current folder)")
    p.add_argument("--static-batch", type=int, default=0, help="fixed batch size (default: dynamic for ONNX, 1 for TFLite)")
    p.add_argument("--opset", type=int, default=17)
    p.add_argument("--warp", choices=("separable", "gridsample"), default="separable", help="how the warp between blocks is written")
    p.add_argument("--quant-format", choices=("qdq", "qoperator"), default="qdq")
    p.add_argument("--calibration", default="embedded:train+procedural", help="image source of the calibration pairs")
    p.add_argument("--calibration-pairs", type=int, default=256)
    p.add_argument("--calibration-gamma", choices=("gamma1", "gamma2"), default="",
                   help="warp range of the calibration pairs (default: the one the model was trained on)")
    p.add_argument("--float-head", action="store_true",
                   help="onnx-int8: keep each block's regression output layer (fc2) in float32")
    p.add_argument("--calibration-method", choices=("minmax", "entropy", "percentile"), default="minmax",
                   help="how ONNX Runtime sets each activation's int8 range")
    p.add_argument("--accuracy-pairs", type=int, default=1000, help="pairs per frozen set for the int8 accuracy change (0: skip)")
    p.add_argument("--accuracy-runtime", choices=("onnxruntime", "openvino"), default="onnxruntime",
                   help="runtime that runs both graphs for the accuracy change (openvino: the optional extra)")
    p.add_argument("--edgetpu", action="store_true", help="list the operators an Edge TPU would not run")
    p.add_argument("--tensor-report", default="", metavar="CSV",
                   help="tflite-int8: every operator's int8 output against float32 on one training-distribution pair (not a calibration one), as CSV")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from prgflow.deploy.edgetpu import report_from_onnx, report_from_tflite
    from prgflow.deploy.loading import load_model
    from prgflow.deploy.onnx_export import ExportConfig, export_onnx
    from prgflow.errors import InputError

    model = load_model(args.model)
    if not model.pretrained:
        print(f"note: {model.name} has random weights (speed and format checks only; accuracy figures are meaningless)")
    ext = {"onnx": ".onnx", "onnx-int8": ".int8.onnx", "tflite": ".tflite", "tflite-int8": ".int8.tflite"}[args.format]
    out = args.out or f"{model.name}{ext}"
    if args.static_batch < 0:
        raise InputError("--static-batch must be >= 1 (or 0 for the default)")
    if args.format.startswith("onnx"):
        fp32 = out if args.format == "onnx" else out.replace(".int8.onnx", "") + ".fp32.onnx"
        cfg = ExportConfig(opset=args.opset, dynamic_batch=args.static_batch == 0, batch=args.static_batch or 1, warp=args.warp)
        rep = export_onnx(model.module, fp32, model.in_channels, cfg)
        print(f"wrote {fp32}: opset {rep.opset}, {'dynamic' if rep.dynamic_batch else 'static'} batch, "
              f"parity vs PyTorch {rep.parity_max_abs:.1e}")
        final = fp32
        if args.format == "onnx-int8":
            final = _int8_onnx(args, model, fp32, out)
        if args.edgetpu:
            _print_edgetpu(report_from_onnx(model.name, final))
        return 0
    from prgflow.deploy.tflite import convert_tflite, io_types, quantize_tflite_int8, tflite_ops, tflite_runner

    base = out[: -len(ext)] if out.endswith(ext) else out.removesuffix(".tflite")
    fp32 = out if args.format == "tflite" else base + ".fp32.tflite"
    convert_tflite(model.module, fp32, model.in_channels, batch=args.static_batch or 1, warp=args.warp)
    print(f"wrote {fp32} (float32, static batch {args.static_batch or 1})")
    final = fp32
    if args.format == "tflite-int8":
        from prgflow.deploy.quantize import calibration_batches

        final = quantize_tflite_int8(fp32, out, calibration_batches(model.in_channels, _quant_config(args, model)))
        print(f"wrote {final} (int8 weights and activations; graph input {io_types(final)[0]}, output {io_types(final)[1]})")
        if args.tensor_report:
            _write_tensor_report(args.tensor_report, fp32, final, model, args)
        if args.accuracy_pairs > 0:
            runners = [tflite_runner(n, p, os.cpu_count() or 1) for n, p in (("fp32", fp32), ("int8", final))]
            _print_accuracy_change(runners, model, args.accuracy_pairs, "the LiteRT interpreter")
    if args.edgetpu:
        from prgflow.deploy.tflite import float32_ops

        _print_edgetpu(report_from_tflite(model.name, tflite_ops(final), io_types(final), float32_ops(final)))
    return 0


def _write_tensor_report(path: str, fp32: str, int8: str, model, args: argparse.Namespace) -> None:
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
    print(f"wrote {path}: {len(rows)} operators" + (f"; largest relative error {worst['max_abs_error'] / (worst['fp32_max_abs'] + 1e-12):.2f} "
                                                     f"at {worst['op']} {worst['tensor']}" if worst else ""))


def _int8_onnx(args: argparse.Namespace, model, fp32: str, out: str) -> str:
    from prgflow.deploy.quantize import quantize_model
    from prgflow.deploy.runtimes import RuntimeConfig, ort_runner

    qc = _quant_config(args, model)
    quantize_model(fp32, model.in_channels, qc, out)
    print(f"wrote {out}: {qc.describe()}")
    if args.accuracy_pairs > 0:
        rc = RuntimeConfig(threads=os.cpu_count() or 1)
        if args.accuracy_runtime == "openvino":
            from prgflow.deploy.openvino_runtime import openvino_runner_fn
            from prgflow.deploy.runtimes import Runner

            runners = [Runner(n, openvino_runner_fn(p, rc.threads)[0], p) for n, p in (("fp32", fp32), ("int8", out))]
        else:
            runners = [ort_runner("fp32", fp32, rc, ""), ort_runner("int8", out, rc, "")]
        _print_accuracy_change(runners, model, args.accuracy_pairs, args.accuracy_runtime)
    return out


def _print_accuracy_change(runners, model, pairs: int, runtime: str) -> None:
    from prgflow.deploy.quantize import accuracy_change

    rows = accuracy_change(*runners, model.in_channels, pairs)
    print(f"accuracy change on the frozen sets, both graphs run by {runtime}:")
    print(f"{'set':14} {'fp32 Es':>8} {'int8 Es':>8} {'dEs':>6} {'fp32 Et':>8} {'int8 Et':>8} {'dEt':>6}  (median, paper px)")
    for r in rows:
        print(f"{r['set']:14} {r['fp32_e_scale']:8.2f} {r['int8_e_scale']:8.2f} {r['delta_e_scale']:+6.2f} "
              f"{r['fp32_e_trans']:8.2f} {r['int8_e_trans']:8.2f} {r['delta_e_trans']:+6.2f}")


def _quant_config(args: argparse.Namespace, model):
    from prgflow.deploy.quantize import QuantConfig

    return QuantConfig(quant_format=args.quant_format, source=args.calibration, gamma=args.calibration_gamma or model.gamma,
                       n_pairs=args.calibration_pairs, calibrate_method=args.calibration_method,
                       float_head=args.float_head)


def _print_edgetpu(rep) -> None:
    if rep.fully_mappable:
        print(f"Edge TPU ({rep.source}): every operator is on the supported list")
        return
    ops = ", ".join(f"{k} x{v}" for k, v in rep.unsupported.items()) or "none"
    print(f"Edge TPU ({rep.source}): not supported: {ops}")
    for n in rep.notes:
        print(f"  also: {n}")
