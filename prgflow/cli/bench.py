"""``prgflow bench``: benchmarks, one sub-subcommand each.

``SUB_BENCHMARKS`` maps a name to ``"module:function"``; the function takes the
sub-subparsers object and registers one parser with ``func=``.  A module that
is not in this build is skipped, so another benchmark (e.g. ``speed``) is one
line here plus its own module.
"""

from __future__ import annotations

import argparse
import importlib
import platform

SUB_BENCHMARKS: dict[str, str] = {
    "classical": "prgflow.cli.bench:add_classical",
    "pairs": "prgflow.cli.bench:add_pairs",
    "speed": "prgflow.cli.bench_speed:add_parser",
}


def machine_line() -> str:
    import os

    return f"{platform.machine()} {platform.system()}, {os.cpu_count()} CPU cores, Python {platform.python_version()}"


def _classical(args: argparse.Namespace) -> int:
    import cv2

    from prgflow.baselines import list_baselines
    from prgflow.evaluation.classical import ClassicalBenchConfig, run_classical
    from prgflow.evaluation.tables import trad_methods_markdown, write_markdown, write_rows_json

    methods = tuple(args.methods.split(",")) if args.methods else tuple(list_baselines())
    cfg = ClassicalBenchConfig(methods=methods, gammas=tuple(args.gammas.split(",")), n=args.n, source=args.source, seed=args.seed)
    rows = run_classical(cfg)
    header = [
        "## Classical baselines (paper Table TradMethods)",
        "",
        f"Frozen sets: source `{cfg.source}`, seed {cfg.seed}, n = {cfg.n}; OpenCV {cv2.__version__}; "
        f"machine: {args.machine or machine_line()}.",
    ]
    text = trad_methods_markdown(rows, header)
    print(text)
    if args.markdown:
        write_markdown(args.markdown, text)
    if args.json:
        write_rows_json(args.json, rows)
    return 0


def add_classical(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("classical", help="classical baselines on the frozen gamma1/gamma2 clean and DA sets")
    p.add_argument("--n", type=int, default=1000, help="pairs per frozen set (default 1000)")
    p.add_argument("--methods", default="", help="comma-separated baselines (default: all; see prgflow.baselines)")
    p.add_argument("--gammas", default="gamma1,gamma2", help="comma-separated: gamma1,gamma2")
    p.add_argument("--source", default="embedded:test", help="image source of the frozen sets")
    p.add_argument("--seed", type=int, default=2020)
    p.add_argument("--json", metavar="PATH", help="write the rows as JSON")
    p.add_argument("--markdown", metavar="PATH", help="write the table as Markdown")
    p.add_argument("--machine", default="", help="machine description for the table header")
    p.set_defaults(func=_classical)


def _pairs(args: argparse.Namespace) -> int:
    from prgflow.evaluation.pair_throughput import ThroughputConfig, measure_all
    from prgflow.io_utils import write_json_atomic

    cfg = ThroughputConfig(source=args.source, seconds=args.seconds, batch_size=args.batch_size, refresh_every=args.refresh_every)
    rows = measure_all(cfg)
    print(f"pair stream throughput, one core, source {cfg.source}, refresh every {cfg.refresh_every} pairs")
    print(f"{'input':6} {'DA':4} {'pairs/s':>9}")
    for r in rows:
        print(f"{'grey' if r.grey else 'RGB':6} {'yes' if r.da else 'no':4} {r.pairs_per_s:9.0f}")
    if args.json:
        write_json_atomic(args.json, [r.as_dict() for r in rows])
    return 0


def add_pairs(sub: argparse._SubParsersAction) -> None:
    from prgflow.data.stream import StreamConfig

    p = sub.add_parser("pairs", help="pairs/s of the training pair stream on one core")
    p.add_argument("--source", default=StreamConfig.source, help=f"image source (default {StreamConfig.source})")
    p.add_argument("--seconds", type=float, default=2.0, help="timed seconds per variant")
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--refresh-every", type=int, default=StreamConfig.refresh_every, help="pairs between image-bank refreshes")
    p.add_argument("--json", metavar="PATH", help="write the rows as JSON")
    p.set_defaults(func=_pairs)


def _load(entry: str):
    module, _, func = entry.partition(":")
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as err:
        if err.name == module:
            return None
        raise
    return getattr(mod, func)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("bench", help="benchmarks: classical baselines, pair stream, ...")
    sub = p.add_subparsers(dest="benchmark", metavar="BENCHMARK")
    for entry in SUB_BENCHMARKS.values():
        add = _load(entry)
        if add is not None:
            add(sub)
    p.set_defaults(func=lambda _args: (p.print_help(), 2)[1])
