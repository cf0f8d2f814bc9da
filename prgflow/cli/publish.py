"""``prgflow publish RUN_DIR NAME``: ship a trained run (weights, config, eval, curve).

The run's files (``best.safetensors``, ``config.json``, ``last.json``), the name,
``--n`` and the output folders are checked before the evaluation starts.
"""

from __future__ import annotations

import argparse
import os


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("publish", help="turn a finished training run into a shipped model", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", help="the out_dir of a training run")
    p.add_argument("name", help="e.g. resnet4-t2s2-large")
    p.add_argument("--package-root", default=os.path.join("prgflow", "pretrained"))
    p.add_argument("--docs-root", default=os.path.join("docs", "models"))
    p.add_argument("--n", type=int, default=1000, help="pairs per frozen evaluation set (default 1000)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from prgflow.evaluation.report import format_eval_table
    from prgflow.training.publish import publish

    rows = publish(args.run_dir, args.name, args.package_root, args.docs_root, args.n)
    print(format_eval_table(rows))
    return 0
