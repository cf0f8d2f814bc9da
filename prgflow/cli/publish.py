"""``prgflow publish RUN_DIR NAME``: ship a trained run (weights, config, eval, curve).

The run's files (``best.safetensors``, ``config.json``, ``last.json``), the name,
``--n`` and the output folders are checked before the evaluation starts.
"""

from __future__ import annotations

import argparse
import os

from prgflow.cli.options import add_json_option, write_json_result


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("publish", help="turn a finished training run into a shipped model", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", help="the out_dir of a training run")
    p.add_argument("name", help="e.g. resnet4-t2s2-large")
    p.add_argument("--package-root", default=os.path.join("prgflow", "pretrained"))
    p.add_argument("--docs-root", default=os.path.join("docs", "models"))
    p.add_argument("--n", type=int, default=1000, help="pairs per frozen evaluation set (default 1000)")
    add_json_option(p, "the model and docs folders, their files and the eval rows")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from prgflow.evaluation.report import format_eval_table
    from prgflow.training.publish import publish

    rows = publish(args.run_dir, args.name, args.package_root, args.docs_root, args.n)
    print(format_eval_table(rows))
    model_dir, docs_dir = os.path.join(args.package_root, args.name), os.path.join(args.docs_root, args.name)
    write_json_result(args.json, {"name": args.name, "run_dir": args.run_dir, "model_dir": model_dir, "docs_dir": docs_dir,
                                  "files": _files(model_dir) + _files(docs_dir), "eval": rows})
    return 0


def _files(folder: str) -> list[str]:
    """The files in ``folder`` (what the model folder now holds), sorted."""
    return [os.path.join(folder, n) for n in sorted(os.listdir(folder)) if os.path.isfile(os.path.join(folder, n))]
