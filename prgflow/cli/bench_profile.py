"""``prgflow bench profile MODEL``: per-operator time of the exported graph in ONNX Runtime and/or OpenVINO."""

from __future__ import annotations

import argparse

from prgflow.cli.options import add_json_option, check_names, check_outputs, name_list, positive_int, write_json_result


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("profile", help="where the time goes: per-operator kernel time of a model's ONNX graph")
    p.add_argument("model", help="pretrained name, checkpoint, registered architecture or ARCH:SIZE:WARPS (speed only)")
    p.add_argument("--runtimes", default="onnxruntime", help="comma-separated: onnxruntime, openvino")
    p.add_argument("--int8", action="store_true", help="profile the QDQ int8 graph instead of the fp32 one")
    p.add_argument("--threads", type=positive_int, default=1, help="runtime threads (default 1)")
    p.add_argument("--batch", type=positive_int, default=1, help="pairs per call (default 1)")
    p.add_argument("--runs", type=positive_int, default=300, help="profiled calls (default 300)")
    p.add_argument("--workdir", default="", help="folder for the exported graphs (default: a fresh temporary one)")
    p.add_argument("--markdown", metavar="PATH", default="", help="also write the tables here")
    add_json_option(p, "the profiles (per-operator rows of each runtime)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from prgflow.estimators.deploy_model import load_model
    from prgflow.deploy.profile import PROFILERS, profile_markdown
    from prgflow.deploy.runtimes import RuntimeConfig, fp32_onnx, int8_onnx
    from prgflow.deploy.speed import machine_name
    from prgflow.io_utils import write_text_atomic

    check_outputs(args, files=("markdown", "json"), dirs=("workdir",))
    names = name_list(args.runtimes)
    check_names("--runtimes", names, tuple(PROFILERS))
    model = load_model(args.model)
    cfg = RuntimeConfig(threads=args.threads, workdir=args.workdir)
    path = int8_onnx(model, cfg)[0] if args.int8 else fp32_onnx(model, cfg)
    machine = machine_name()
    parts, doc = [], {"model": model.name, "graph": "int8 QDQ" if args.int8 else "fp32 separable", "machine": machine,
                      "threads": args.threads, "batch": args.batch, "runs": args.runs, "profiles": {}}
    for rt in names:
        rows = PROFILERS[rt](path, threads=args.threads, runs=args.runs, batch=args.batch)
        title = f"{model.name}, {doc['graph']} graph, {rt}, {args.threads} thread(s), batch {args.batch}"
        parts.append(profile_markdown(rows, title))
        doc["profiles"][rt] = [r.as_dict() for r in rows]
    text = f"Machine: {machine}\n\n" + "\n".join(parts)
    print(text)
    if args.markdown:
        write_text_atomic(args.markdown, text)
    write_json_result(args.json, doc)
    return 0
