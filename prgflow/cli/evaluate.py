"""``prgflow eval MODEL``: a network, a refined estimator or a classical baseline on the frozen gamma1/gamma2 clean/DA sets."""

from __future__ import annotations

import argparse

from prgflow.cli.options import add_json_option, check_outputs, positive_int, write_json_result
from prgflow.data.frozen import ALL_SET_NAMES, DEFAULT_N, SET_NAMES


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("eval", help="evaluate a network (or a classical baseline) on the frozen test sets")
    p.add_argument("model", help="shipped model name, run folder or .safetensors; NAME+lk refined; NET@RUNTIME "
                                 "exported (e.g. resnet4-t2s2-large@ort-int8); or a classical baseline (fft, surf, "
                                 "orb, fast, brisk, harris, ecc, px4flow); grammar: prgflow.estimators.registry")
    p.add_argument("--n", type=positive_int, default=DEFAULT_N, help=f"pairs per set (default {DEFAULT_N})")
    p.add_argument("--source", default="embedded:test", help="image source of the test pairs")
    p.add_argument("--sets", nargs="+", default=list(SET_NAMES), choices=ALL_SET_NAMES,
                   help="frozen sets (default: the paper's four; flight-clean/flight-da: flight-like motion, almost no zoom)")
    p.add_argument("--per-image", action="store_true",
                   help="also split each set's errors by the source image its pairs were cut from")
    p.add_argument("--presmooth", action=argparse.BooleanOptionalAction, default=True,
                   help="a trained network blurs noisy pairs first (the default input path, docs/robustness.md); "
                        "--no-presmooth measures the network as trained (its eval.json)")
    add_json_option(p, "the rows")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from prgflow.evaluation.report import evaluate_named_model, format_eval_table

    check_outputs(args, files=("json",))
    rows = evaluate_named_model(args.model, sets=args.sets, n=args.n, source=args.source, per_image=args.per_image,
                                presmooth=args.presmooth)
    print(format_eval_table(rows))
    write_json_result(args.json, rows)
    return 0
