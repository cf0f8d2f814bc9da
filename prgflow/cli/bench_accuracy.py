"""``prgflow bench accuracy MODEL --runtimes ort-fp32,openvino-bf16,...``: accuracy change per runtime."""

from __future__ import annotations

import argparse
import shlex
import sys

from prgflow.cli.options import add_json_option, check_names, check_outputs, name_list, nonneg_int, positive_int, write_json_result


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("accuracy", help="median error of one model under several runtimes (fp32, bf16, int8) on the frozen sets")
    p.add_argument("model", help="pretrained name or checkpoint (random weights give meaningless errors)")
    p.add_argument("--runtimes", default="ort-fp32,ort-int8",
                   help="comma-separated runtimes (see prgflow bench speed); the first is the reference")
    p.add_argument("--pairs", type=positive_int, default=1000, help="pairs per frozen set")
    p.add_argument("--sets", default="", help="comma-separated frozen sets (default: all four)")
    p.add_argument("--threads", type=nonneg_int, default=0, help="runtime threads (0: all cores)")
    p.add_argument("--workdir", default="", help="folder for the exported graphs (default: a fresh temporary one)")
    p.add_argument("--markdown", metavar="PATH", default="")
    add_json_option(p, "the model, machine, command and rows")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import os

    from prgflow.data import ALL_SET_NAMES, SET_NAMES
    from prgflow.estimators.deploy_model import load_model
    from prgflow.evaluation.runtime_accuracy import runtime_accuracy, runtime_accuracy_markdown
    from prgflow.deploy.runtimes import RUNTIMES
    from prgflow.deploy.runner import RuntimeConfig
    from prgflow.deploy.speed import machine_name
    from prgflow.io_utils import write_text_atomic

    check_outputs(args, files=("markdown", "json"), dirs=("workdir",))
    names = name_list(args.runtimes)
    check_names("--runtimes", names, RUNTIMES.names())
    sets = name_list(args.sets) or SET_NAMES
    check_names("--sets", sets, ALL_SET_NAMES, kind="frozen set")
    model = load_model(args.model)
    if not model.pretrained:
        print(f"note: {model.name} has random weights; its errors are meaningless (use a trained model)")
    cfg = RuntimeConfig(threads=args.threads or os.cpu_count() or 1, workdir=args.workdir)
    runners = {n: RUNTIMES.get(n)(model, cfg) for n in names}
    rows = runtime_accuracy(runners, model.in_channels, args.pairs, sets)
    machine = machine_name()
    command = "prgflow " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:2] == ["bench"] else "prgflow bench accuracy"
    text = runtime_accuracy_markdown(rows, model.name, machine, command)
    print(text)
    if args.markdown:
        write_text_atomic(args.markdown, text)
    write_json_result(args.json, {"model": model.name, "machine": machine, "command": command, "rows": rows})
    return 0
