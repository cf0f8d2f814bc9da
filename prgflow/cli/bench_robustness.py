"""``prgflow bench robustness``: classical baselines, networks and refined estimators on the same pairs,
clean, under DA and under camera noise, with a severity sweep (:mod:`prgflow.evaluation.robustness`).

    prgflow bench robustness --estimators resnet4-t2s2-large resnet4-t2s2-large+lk \\
        --severity 0,0.5,1,1.5 --camera-noise --n 200 --json R.json --md R.md --plot R.png

With ``--json`` the file doubles as a cache: each finished (method, set, severity) row is saved at once, and a
rerun of the same ``--n``/``--source``/``--seed`` reuses it (``--fresh`` ignores it).  ``--json -`` (standard
output) keeps no cache.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import sys
from dataclasses import replace

from prgflow.table import Col, markdown_lines

PERTURBATION_AXIS = {"da": "severity k: k x the paper's DA ranges", "camera": "severity k: k x the flight camera's blur and noise"}


def add_parser(sub: argparse._SubParsersAction) -> None:
    from prgflow.cli.options import add_json_option, nonneg_int, positive_float, positive_int
    from prgflow.data.frozen import ALL_SET_NAMES, DEFAULT_N, DEFAULT_SEED
    from prgflow.evaluation.robustness import BASIN_PX, COMPONENT_THRESHOLD_PX, DEFAULT_BASELINES, MAX_SEVERITY

    p = sub.add_parser("robustness", help="baselines, networks and NAME+lk side by side on clean, DA and camera-noise "
                                          "pairs; failure rate against severity")
    p.add_argument("--baselines", default=",".join(DEFAULT_BASELINES),
                   help=f"comma-separated classical baselines (default {','.join(DEFAULT_BASELINES)}; '' for none)")
    p.add_argument("--estimators", nargs="*", default=[], metavar="NAME",
                   help="networks, checkpoints and refined estimators (NAME+lk), space- or comma-separated")
    p.add_argument("--sets", default=",".join(ALL_SET_NAMES),
                   help="comma-separated sets: gamma1/gamma2/flight x clean/da, or MOTION-camera (default: the six frozen sets)")
    p.add_argument("--severity", default="1", metavar="K[,K...]",
                   help=f"DA (and camera-noise) strength, 0..{MAX_SEVERITY:g} times the paper's ranges; a list makes a sweep")
    p.add_argument("--camera-noise", action="store_true",
                   help="also degrade each motion's clean pairs like the flight camera (blur, exposure, shot and read noise) at every severity")
    p.add_argument("--n", type=positive_int, default=DEFAULT_N, help=f"pairs per set (default {DEFAULT_N})")
    p.add_argument("--source", default="embedded:test", help="image source of the pairs")
    p.add_argument("--seed", type=nonneg_int, default=DEFAULT_SEED)
    p.add_argument("--fail-px", type=positive_float, default=COMPONENT_THRESHOLD_PX,
                   help=f"a pair fails when E_scale or E_trans exceeds this (paper px, default {COMPONENT_THRESHOLD_PX:g})")
    p.add_argument("--basin-px", type=positive_float, default=BASIN_PX,
                   help=f"a start is inside the refinement's basin when both errors are within this (default {BASIN_PX:g}, docs/robustness.md)")
    p.add_argument("--measure-basin", action="store_true",
                   help="also measure the Lucas-Kanade basin on the first <= 80 gamma1-clean pairs (into the JSON and the report)")
    add_json_option(p, "all rows (a file is also the cache of a resumable run)")
    p.add_argument("--no-presmooth", action="store_true",
                   help="feed trained networks the patches as given (default: noisy pairs are blurred first, "
                        "prgflow.estimators.presmooth)")
    p.add_argument("--no-denoise", action="store_true",
                   help="let refined estimators align noisy pairs as given (default: denoised first, "
                        "prgflow.refinement.denoise)")
    p.add_argument("--md", metavar="PATH", default="", help="the tables as Markdown")
    p.add_argument("--plot", metavar="PATH", default="", help="PNG: failure rate against severity, one line per method")
    p.add_argument("--fresh", action="store_true", help="ignore the rows already in --json")
    p.add_argument("--machine", default="", help="machine description for the report (default: read from the CPU)")
    p.set_defaults(func=run)


def _split(values: list[str] | str) -> list[str]:
    items = [values] if isinstance(values, str) else values
    return [x.strip() for v in items for x in v.split(",") if x.strip()]


def _severities(text: str) -> tuple[float, ...]:
    from prgflow.errors import InputError

    try:
        return tuple(float(v) for v in _split(text))
    except ValueError:
        raise InputError(f"--severity {text!r}: not a list of numbers; give severities in [0, 1.5], comma-separated, e.g. 0,0.5,1,1.5") from None


def build_config(args: argparse.Namespace):
    """The typed config of the arguments, sets and severities checked (nothing runs yet; methods: :func:`run`)."""
    from prgflow.errors import InputError
    from prgflow.evaluation.robustness import RobustnessConfig, check_severities, parse_condition_set

    cfg = RobustnessConfig(
        methods=tuple(_split(args.baselines) + _split(args.estimators)), sets=tuple(_split(args.sets)),
        severities=_severities(args.severity), camera_noise=args.camera_noise, n=args.n, source=args.source,
        seed=args.seed, threshold_px=args.fail_px, basin_px=args.basin_px, presmooth=not args.no_presmooth,
        denoise=not args.no_denoise,
    )
    if not cfg.sets:
        raise InputError("--sets is empty; give e.g. gamma1-clean,gamma1-da")
    try:
        for name in cfg.sets:
            parse_condition_set(name)
    except InputError as err:
        raise InputError(f"--sets: {err}") from None
    try:
        check_severities(cfg.severities)
    except InputError as err:
        raise InputError(f"--severity: {err}") from None
    return cfg


def check_methods_of(args: argparse.Namespace) -> tuple[str, ...]:
    """The methods of ``--baselines`` then ``--estimators``, each built once; InputError naming the option."""
    from prgflow.errors import InputError
    from prgflow.evaluation.robustness import check_methods

    methods = check_methods(_split(args.baselines), "--baselines") + check_methods(_split(args.estimators), "--estimators")
    if not methods:
        raise InputError("no method to run: --baselines is empty and no --estimators given; e.g. --baselines surf,orb")
    return tuple(dict.fromkeys(methods))


def check_output_paths(args: argparse.Namespace) -> None:
    import importlib.util

    from prgflow.cli.options import check_outputs, check_plot_path
    from prgflow.errors import InputError

    check_outputs(args, files=("json", "md", "plot"))
    if args.plot:
        check_plot_path(args.plot, "--plot")
    if args.plot and importlib.util.find_spec("matplotlib") is None:
        raise InputError(f"--plot {args.plot}: needs matplotlib; install it (pip install matplotlib) or drop --plot")


INF_WHEN_NULL = ("e_scale", "e_trans", "e_trans_true_px", "e_scale_p90", "e_trans_p90")  # JSON null = inf here


def load_cache(path: str, fingerprint: dict, fresh: bool) -> tuple[dict[str, dict], dict]:
    """Rows (by key) and document of an earlier run of the same fingerprint in ``path``; ({}, {}) if none or ``fresh``."""
    from prgflow.errors import InputError

    if not path or fresh or not os.path.exists(path):
        return {}, {}
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
        rows = {r["key"]: r for r in doc["rows"]}
        same = doc["fingerprint"] == fingerprint
    except (OSError, ValueError, KeyError, TypeError):
        raise InputError(f"--json {path}: exists but is not a robustness result; remove it, choose another path "
                         "or pass --fresh to overwrite it") from None
    if not same:
        print(f"note: {path} holds rows of another configuration ({doc['fingerprint']}); starting afresh", file=sys.stderr)
        return {}, {}
    for r in rows.values():  # strict JSON wrote the infinite medians of mostly failed sets as null
        r.update({k: math.inf for k in INF_WHEN_NULL if r.get(k, 0) is None})
    return rows, doc


def _machine(args: argparse.Namespace) -> str:
    from prgflow.deploy.speed import machine_name

    return args.machine or machine_name()


def _command() -> str:
    return "prgflow " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:2] == ["bench"] else "prgflow bench robustness"


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from prgflow.cli.options import STDOUT, write_json_result
    from prgflow.evaluation.robustness import curves, run_robustness
    from prgflow.io_utils import write_json_atomic, write_text_atomic

    cfg = build_config(args)
    check_output_paths(args)
    cfg = replace(cfg, methods=check_methods_of(args))
    cache_file = "" if args.json == STDOUT else args.json  # standard output is no cache
    cache, old = load_cache(cache_file, cfg.fingerprint(), args.fresh)
    doc = {"fingerprint": cfg.fingerprint(), "config": {**cfg.__dict__}, "machine": _machine(args), "command": _command()}
    if args.measure_basin:
        doc["basin_curve"] = _measure_basin(cfg)
    elif "basin_curve" in old:
        doc["basin_curve"] = old["basin_curve"]
    if cache:
        print(f"resuming: {len(cache)} rows from {args.json}", file=sys.stderr)

    def save(row: dict) -> None:
        cache[row["key"]] = row
        if cache_file:
            write_json_atomic(cache_file, {**doc, "rows": list(cache.values())})

    rows = run_robustness(cfg, cached=cache, on_row=save, progress=lambda it, **kw: tqdm(it, **kw))
    doc["curves"] = [c.as_dict() for c in curves(rows)]
    text = report_markdown(rows, doc, cfg, args.plot)
    print(text)
    if args.json:
        keys = {r["key"] for r in rows}
        write_json_result(args.json, {**doc, "rows": rows + [r for k, r in cache.items() if k not in keys]})
    if args.md:
        write_text_atomic(args.md, text)
    if args.plot:
        plot_curves(rows, args.plot, f"n = {cfg.n} pairs a set, fail = E_scale or E_trans > {cfg.threshold_px:g} paper px")
    return 0


def _measure_basin(cfg) -> list[dict]:
    from prgflow.data.frozen import frozen_set
    from prgflow.evaluation.robustness import measure_basin

    fs = frozen_set("gamma1-clean", min(cfg.n, 80), cfg.source, cfg.seed)
    return measure_basin(fs, (2, 4, 6, 8, 10, 12, 16, 20), cfg.threshold_px)


# ---------------------------------------------------------------- presentation


def _num(x: object, digits: int = 2) -> str:
    if x == math.inf:
        return "inf"  # more than half the pairs without an estimate
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.{digits}f}"


def _pct(x: object) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def _basin(r: dict) -> str:
    return _pct(r["basin_share"]) + ("" if r["basin_of"] == r["method"] else f" ({r['basin_of']})")


def _pair(a: str, b: str):
    return lambda r: f"{_num(r[a])} / {_num(r[b])}"


DETAIL_COLUMNS = (
    Col("method", "method"), Col(_pair("e_scale", "e_trans"), "median E_scale / E_trans"),
    Col(_pair("e_scale_mean", "e_trans_mean"), "mean E_scale / E_trans"), Col(lambda r: _num(r["accuracy"], 1), "A"),
    Col(lambda r: _pct(r["fail_scale"]), "fail E_s > t"), Col(lambda r: _pct(r["fail_trans"]), "fail E_t > t"),
    Col(lambda r: f"**{_pct(r['fail_either'])}**", "**fail either > t**"),
    Col(lambda r: _pct(r["failure_rate_sum_10px"]), "fail sum > 10 or none"),
    Col(lambda r: _pct(r["no_estimate_rate"]), "no estimate"), Col(_basin, "start in basin"),
    Col(lambda r: _num(r["ms_per_pair"], 1), "ms/pair"),
)


def detail_table(rows: list[dict]) -> list[str]:
    """One Markdown table (the rows of one set)."""
    return markdown_lines(rows, DETAIL_COLUMNS)


def sweep_table(rows: list[dict], motion: str, perturbation: str) -> list[str]:
    """Failure rate (either component) per method and severity, the clean set at 0."""
    from prgflow.evaluation.robustness import curves

    cs = [c for c in curves(rows) if c.motion == motion and c.perturbation == perturbation]
    if not cs:
        return []
    sev = sorted({k for c in cs for k in c.severity})
    cols = [Col("method", "method"),
            *(Col(lambda c, k=k: _pct(dict(zip(c.severity, c.fail_either)).get(k)), f"k = {k:g}") for k in sev)]
    return markdown_lines(cs, cols)


def report_markdown(rows: list[dict], doc: dict, cfg, plot: str = "") -> str:
    sets = list(dict.fromkeys(r["set"] for r in rows))
    t = f"{cfg.threshold_px:g}"
    lines = [
        "## Robustness benchmark", "",
        f"Command: `{doc['command']}`  ",
        f"Machine: {doc['machine']}; one thread per method (CPU time of the thread, one pair a call).  ",
        f"Pairs: {cfg.n} a set, source `{cfg.source}`, seed {cfg.seed}; every set of one motion shares its crops and labels.  ",
        f"Errors in paper px (E_scale = |ds| x 90.5, E_trans = 64 |dt|); t = {t} px; A = the paper's accuracy against "
        f"the identity on the same pairs; mean over the pairs with an estimate; no estimate counts as a failure. "
        f"Start in basin: share of pairs whose estimate (for NAME+lk: NAME's, the start it refines) has both errors "
        f"<= {cfg.basin_px:g} px, the measured Lucas-Kanade convergence range (docs/robustness.md).  ",
        "Trained networks: " + ("noisy pairs pre-smoothed (prgflow.estimators.presmooth)." if cfg.presmooth
                                else "fed the patches as given (--no-presmooth)."),
    ]
    if not cfg.denoise:
        lines[-1] += "  Refined estimators: every pair aligned as given (--no-denoise)."
    if "basin_curve" in doc:
        lines += ["", "Lucas-Kanade basin, measured now (starts r px off the truth in zoom and in translation, share "
                      f"ending within {t} px per component): "
                  + ", ".join(f"r = {p['radius_px']:g}: {_pct(p['converged'])}" for p in doc["basin_curve"])]
    for s in sets:
        set_rows = [r for r in rows if r["set"] == s]
        if set_rows[0]["severity"] not in (0.0, 1.0):
            continue  # a point of a sweep: in the sweep tables and the JSON
        lines += ["", f"### {s}", "", *detail_table(set_rows)]
    kinds = list(dict.fromkeys((r["motion"], r["perturbation"]) for r in rows if r["perturbation"] != "clean"))
    if len({r["severity"] for r in rows if r["perturbation"] != "clean"}) > 1:
        lines += ["", f"### Failure rate (E_scale or E_trans > {t} px) against severity", ""]
        for motion, kind in kinds:
            lines += [f"{motion}, {kind} ({PERTURBATION_AXIS[kind]}; k = 0 is the clean set):", "", *sweep_table(rows, motion, kind), ""]
        if plot:
            lines += [f"Plot: `{os.path.basename(plot)}`."]
    return "\n".join(lines).rstrip() + "\n"


def plot_curves(rows: list[dict], path: str, subtitle: str = "") -> None:
    """PNG: one panel per (perturbation, motion), failure rate (either component) against severity, a line per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from prgflow.evaluation.robustness import curves
    from prgflow.io_utils import atomic_path

    cs = curves(rows)
    kinds = list(dict.fromkeys(c.perturbation for c in cs)) or ["da"]
    motions = list(dict.fromkeys(c.motion for c in cs)) or ["gamma1"]
    methods = list(dict.fromkeys(r["method"] for r in rows))
    fig, axes = plt.subplots(len(kinds), len(motions), figsize=(4.2 * len(motions), 3.4 * len(kinds)), squeeze=False)
    for i, kind in enumerate(kinds):
        for j, motion in enumerate(motions):
            ax = axes[i][j]
            for c in cs:
                if c.perturbation == kind and c.motion == motion:
                    ax.plot(c.severity, [100 * f for f in c.fail_either], marker="o", ms=3,
                            color=f"C{methods.index(c.method) % 10}", label=c.method)
            ax.set_title(f"{motion}, {kind}", fontsize=10)
            ax.set_xlabel(PERTURBATION_AXIS.get(kind, "severity"), fontsize=8)
            ax.set_ylabel("failures (%)", fontsize=8)
            ax.set_ylim(-2, 102)
            ax.grid(alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 6) or 1, fontsize=8)
    fig.suptitle(f"Failure rate against severity; {subtitle}", fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 0.96))
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format=os.path.splitext(path)[1][1:].lower())
    plt.close(fig)
