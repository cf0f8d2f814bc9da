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
from prgflow.deploy.export_job import FORMATS, LITERT, SUFFIXES, ExportOptions, ExportResult, export_model
from prgflow.errors import InputError, PRGFlowError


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
    p.add_argument("--ship", action="store_true",
                   help="onnx, a shipped model: write its graph into its folder with graph.json (weights sha256, parity, "
                        "frozen-set medians against PyTorch on --accuracy-pairs pairs a set): what NAME@ort-fp32 and the "
                        "base install (no PyTorch) run")
    p.add_argument("--tensor-report", default="", metavar="CSV",
                   help="tflite-int8: every operator's int8 output against float32 on one training-distribution pair (not a calibration one), as CSV")
    add_json_option(p, "the files written and the parity, accuracy-change and Edge TPU figures")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from prgflow.estimators.deploy_model import load_model
    from prgflow.evaluation.runtime_accuracy import accuracy_change

    check_options(args)
    if args.ship:
        return _ship(args)
    model = load_model(args.model)
    options = export_options(args)
    check_output_paths(args, *options.paths(model.name))
    if not model.pretrained:
        print(f"note: {model.name} has random weights (speed and format checks only; accuracy figures are meaningless)")
    result = export_model(model, options, accuracy=accuracy_change, on_step=_print_step)
    write_json_result(args.json, result.to_dict())
    return 0


def export_options(args: argparse.Namespace) -> ExportOptions:
    return ExportOptions(format=args.format, out=args.out, static_batch=args.static_batch, opset=args.opset, warp=args.warp,
                         quant_format=args.quant_format, calibration=args.calibration,
                         calibration_pairs=args.calibration_pairs, calibration_gamma=args.calibration_gamma,
                         calibration_method=args.calibration_method, float_head=args.float_head,
                         accuracy_pairs=args.accuracy_pairs, accuracy_runtime=args.accuracy_runtime, edgetpu=args.edgetpu,
                         tensor_report=args.tensor_report)


def _ship(args: argparse.Namespace) -> int:
    from prgflow.deploy.ship import ship_graph
    from prgflow.shipped import GRAPH_FILE, is_shipped, shipped_dir

    if args.format != "onnx" or args.out or args.static_batch or args.edgetpu or args.opset != 17 or args.warp != "separable":
        raise InputError("--ship writes the default graph (onnx, opset 17, dynamic batch, separable warp) into the "
                         "model's folder: drop --format/--out/--static-batch/--opset/--warp/--edgetpu")
    if not is_shipped(args.model):
        raise InputError(f"--ship needs a shipped model name, not {args.model!r} (prgflow models --pretrained lists them)")
    info = ship_graph(args.model, n=args.accuracy_pairs)
    path = os.path.join(shipped_dir(args.model), GRAPH_FILE)
    print(f"wrote {path}: opset {info['opset']}, {info['nodes']} nodes, parity vs PyTorch {info['parity_max_abs']:.1e}")
    for r in info.get("accuracy", []):
        print(f"  {r['set']:<14} PyTorch {r['torch_e_scale']:.3f} / {r['torch_e_trans']:.3f}  graph "
              f"{r['graph_e_scale']:.3f} / {r['graph_e_trans']:.3f} paper px (n = {r['n']})")
    write_json_result(args.json, {"model": args.model, "out": path, **info})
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


def _print_step(step: str, result: ExportResult) -> None:
    """The lines of one finished step (prgflow.deploy.export_job.STEPS), as it finishes."""
    _PRINTERS[step](result)


def _print_float32(result: ExportResult) -> None:
    fp32 = result.files[0]
    if result.opset is not None:
        print(f"wrote {fp32}: opset {result.opset}, {'dynamic' if result.dynamic_batch else 'static'} batch, "
              f"parity vs PyTorch {result.parity_max_abs:.1e}")
    else:
        print(f"wrote {fp32} (float32, static batch {result.static_batch})")


def _print_int8(result: ExportResult) -> None:
    if result.quantization is not None:
        print(f"wrote {result.out}: {result.quantization}")
    else:
        print(f"wrote {result.files[1]} (int8 weights and activations; graph input {result.input_type}, "
              f"output {result.output_type})")


def _print_tensor_report(result: ExportResult) -> None:
    rep = result.tensor_report
    worst = rep.largest_at
    print(f"wrote {rep.path}: {rep.operators} operators" + (f"; largest relative error {rep.largest_relative_error:.2f} "
                                                            f"at {worst['op']} {worst['tensor']}" if worst else ""))


def _print_accuracy(result: ExportResult) -> None:
    runtime = "the LiteRT interpreter" if result.accuracy_runtime == LITERT else result.accuracy_runtime
    print(f"accuracy change on the frozen sets, both graphs run by {runtime}:")
    print(f"{'set':14} {'fp32 Es':>8} {'int8 Es':>8} {'dEs':>6} {'fp32 Et':>8} {'int8 Et':>8} {'dEt':>6}  (median, paper px)")
    for r in result.accuracy_change:
        print(f"{r['set']:14} {r['fp32_e_scale']:8.2f} {r['int8_e_scale']:8.2f} {r['delta_e_scale']:+6.2f} "
              f"{r['fp32_e_trans']:8.2f} {r['int8_e_trans']:8.2f} {r['delta_e_trans']:+6.2f}")


def _print_edgetpu(result: ExportResult) -> None:
    rep = result.edgetpu
    if rep.fully_mappable:
        print(f"Edge TPU ({rep.source}): every operator is on the supported list")
        return
    ops = ", ".join(f"{k} x{v}" for k, v in rep.unsupported.items()) or "none"
    print(f"Edge TPU ({rep.source}): not supported: {ops}")
    for n in rep.notes:
        print(f"  also: {n}")


_PRINTERS = {"float32": _print_float32, "int8": _print_int8, "tensor_report": _print_tensor_report,
             "accuracy": _print_accuracy, "edgetpu": _print_edgetpu}
