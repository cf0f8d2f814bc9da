"""``prgflow bench``: benchmarks, one sub-subcommand each.

``SUB_BENCHMARKS`` maps a name to ``"module:function"``; the function takes the
sub-subparsers object and registers one parser with ``func=``.  Another
benchmark is one line here plus its own module; a registered module that cannot
be imported is an error, never silently skipped.

Every sub-benchmark checks its options and output paths before it measures
anything (:mod:`prgflow.cli.options`).
"""

from __future__ import annotations

import argparse
import importlib
import platform

from prgflow.cli.options import (
    add_json_option,
    check_names,
    check_outputs,
    check_plot_path,
    name_list,
    nonneg_int,
    positive_float,
    positive_int,
    write_json_result,
)
from prgflow.errors import InputError

SUB_BENCHMARKS: dict[str, str] = {
    "classical": "prgflow.cli.bench:add_classical",
    "pairs": "prgflow.cli.bench:add_pairs",
    "speed": "prgflow.cli.bench_speed:add_parser",
    "confidence": "prgflow.cli.bench:add_confidence",
    "profile": "prgflow.cli.bench_profile:add_parser",
    "accuracy": "prgflow.cli.bench_accuracy:add_parser",
    "robustness": "prgflow.cli.bench_robustness:add_parser",
}


def machine_line() -> str:
    import os

    return f"{platform.machine()} {platform.system()}, {os.cpu_count()} CPU cores, Python {platform.python_version()}"


def _classical(args: argparse.Namespace) -> int:
    import cv2

    from prgflow.baselines import list_baselines
    from prgflow.evaluation.classical import ClassicalBenchConfig, run_classical
    from prgflow.evaluation.tables import rows_to_json, trad_methods_markdown, write_markdown

    check_outputs(args, files=("json", "markdown"))
    methods = name_list(args.methods) if args.methods.strip() else tuple(list_baselines())
    check_estimators("--methods", methods)
    check_names("--gammas", name_list(args.gammas), ("gamma1", "gamma2"))
    cfg = ClassicalBenchConfig(methods=methods, gammas=name_list(args.gammas), n=args.n, source=args.source, seed=args.seed)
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
    write_json_result(args.json, rows_to_json(rows))
    return 0


def add_classical(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("classical", help="classical baselines on the frozen gamma1/gamma2 clean and DA sets")
    p.add_argument("--n", type=positive_int, default=1000, help="pairs per frozen set (default 1000)")
    p.add_argument("--methods", default="", help="comma-separated baselines (default: all; see prgflow.baselines)")
    p.add_argument("--gammas", default="gamma1,gamma2", help="comma-separated: gamma1,gamma2")
    p.add_argument("--source", default="embedded:test", help="image source of the frozen sets")
    p.add_argument("--seed", type=nonneg_int, default=2020)
    add_json_option(p, "the rows")
    p.add_argument("--markdown", metavar="PATH", help="write the table as Markdown")
    p.add_argument("--machine", default="", help="machine description for the table header")
    p.set_defaults(func=_classical)


def _pairs(args: argparse.Namespace) -> int:
    from prgflow.evaluation.pair_throughput import ThroughputConfig, measure_all

    check_outputs(args, files=("json",))
    cfg = ThroughputConfig(source=args.source, seconds=args.seconds, batch_size=args.batch_size, refresh_every=args.refresh_every)
    rows = measure_all(cfg)
    print(f"pair stream throughput, one core, source {cfg.source}, refresh every {cfg.refresh_every} pairs")
    print(f"{'input':6} {'DA':4} {'pairs/s':>9}")
    for r in rows:
        print(f"{'grey' if r.grey else 'RGB':6} {'yes' if r.da else 'no':4} {r.pairs_per_s:9.0f}")
    write_json_result(args.json, [r.as_dict() for r in rows])
    return 0


def add_pairs(sub: argparse._SubParsersAction) -> None:
    from prgflow.data.stream import StreamConfig

    p = sub.add_parser("pairs", help="pairs/s of the training pair stream on one core")
    p.add_argument("--source", default=StreamConfig.source, help=f"image source (default {StreamConfig.source})")
    p.add_argument("--seconds", type=positive_float, default=2.0, help="timed seconds per variant")
    p.add_argument("--batch-size", type=positive_int, default=64)
    p.add_argument("--refresh-every", type=positive_int, default=StreamConfig.refresh_every, help="pairs between image-bank refreshes")
    add_json_option(p, "the rows")
    p.set_defaults(func=_pairs)


def _confidence(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from prgflow.evaluation.confidence_bench import ConfidenceBenchConfig, plot_reliability, run_confidence_bench
    from prgflow.io_utils import write_json_atomic

    check_outputs(args, files=("write_calibration", "png", "json"))
    if args.png:
        check_plot_path(args.png, "--png")
    estimators = name_list(args.estimators)
    check_estimators("--estimators", estimators)
    cfg = ConfidenceBenchConfig(estimators=estimators, n=args.n, good_px=args.good_px)
    doc = run_confidence_bench(cfg, progress=lambda it, **kw: tqdm(it, **kw))
    doc["machine"] = args.machine or machine_line()
    cal = doc["calibration"]
    print(f"calibration: P(E_scale + E_trans <= {cal['good_px']:g} px) = logistic({cal['weight']:.3f} x + {cal['bias']:.3f}), "
          f"x = -log10(1 - ZNCC); fitted on {cal['fitted_on']}")
    print(f"{'estimator':26} {'set':13} {'ECE':>6} {'good%':>6} {'kept%':>6} {'fail% all':>9} {'fail% kept':>10} "
          f"{'2px all':>8} {'2px kept':>8} {'med kept':>8}")
    for t in doc["tests"]:
        print(f"{t['estimator'][:26]:26} {t['set']:13} {t['ece']:6.3f} {100 * t['good_rate_all']:6.1f} "
              f"{100 * t['kept_share_conf_0.5']:6.1f} {100 * t['failure_rate_all']:9.1f} {100 * t['failure_rate_kept']:10.1f} "
              f"{100 * t['fail_either_2px_all']:8.1f} {100 * t['fail_either_2px_kept']:8.1f} {t['median_error_kept']:8.2f}")
    print("kept = confidence >= 0.5; errors E_scale + E_trans in paper px; fail = > 10 px or no estimate; "
          "2px = E_scale or E_trans > 2 px (bench robustness's failure)")
    if args.write_calibration:
        write_json_atomic(args.write_calibration, cal)
        print(f"calibration written to {args.write_calibration}")
    if args.png:
        plot_reliability(doc, args.png)
    write_json_result(args.json, doc)
    return 0


def add_confidence(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("confidence", help="calibrate the per-pair confidence (ZNCC) and its reliability on the test sets")
    p.add_argument("--estimators", default="resnet4-t2s2-large,resnet4-t2s2-large+lk,fft",
                   help="comma-separated estimators (baselines, networks, NAME+lk)")
    p.add_argument("--n", type=positive_int, default=500, help="pairs per set")
    p.add_argument("--good-px", type=positive_float, default=2.0, help="a pair is good when E_scale + E_trans <= this (paper px)")
    p.add_argument("--write-calibration", metavar="PATH", help="save the fitted coefficients (the shipped file: prgflow/refinement/confidence.json)")
    p.add_argument("--png", metavar="PATH", help="reliability plot")
    add_json_option(p, "everything (calibration, per-set results, per-pair scores)")
    p.add_argument("--machine", default="")
    p.set_defaults(func=_confidence)


def check_estimators(option: str, names: tuple[str, ...]) -> None:
    """Every name a classical baseline, a shipped network or ``NAME+lk``; else :class:`InputError` naming ``option``."""
    from prgflow.errors import PRGFlowError
    from prgflow.estimators import one_pair_estimator

    if not names:
        raise InputError(f"{option}: no name given; e.g. {option} fft,orb (classical baselines, networks, NAME+lk)")
    for name in names:  # unknown names fail now, before any pair is scored
        try:
            one_pair_estimator(name)
        except PRGFlowError as err:
            raise InputError(f"{option}: {err}") from None


def _load(entry: str):
    """``"module:function"`` -> the function (an import error of our own module propagates: it is a bug)."""
    module, _, func = entry.partition(":")
    return getattr(importlib.import_module(module), func)


def _no_benchmark(_args: argparse.Namespace) -> int:
    raise InputError(f"give a BENCHMARK, one of: {', '.join(SUB_BENCHMARKS)} (prgflow bench --help says what each does)")


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("bench", help="benchmarks: classical baselines, pair stream, speed, confidence, profile, accuracy, ...")
    sub = p.add_subparsers(dest="benchmark", metavar="BENCHMARK")
    for entry in SUB_BENCHMARKS.values():
        _load(entry)(sub)
    p.set_defaults(func=_no_benchmark)
