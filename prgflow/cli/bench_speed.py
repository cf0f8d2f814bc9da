"""``prgflow bench speed``: latency / FPS per architecture x size x runtime x threads x batch."""

from __future__ import annotations

import argparse

from prgflow.cli.options import (
    add_json_option,
    check_input_file,
    check_names,
    check_outputs,
    check_plot_path,
    int_list,
    name_list,
    positive_float,
    positive_int,
    write_json_result,
)
from prgflow.errors import DataError, InputError

DEFAULT_ARCHS = "vanilla,resnet,squeezenet,mobilenet,shufflenet"
SIZES = ("small", "large")
# what a row of an earlier --json run must hold to be re-rendered (prgflow.deploy.speed.rows_to_markdown)
ROW_TEXT_KEYS = ("model", "runtime", "isa")
ROW_NUMBER_KEYS = ("threads", "batch", "pairs_per_s", "latency_ms", "latency_p10_ms", "latency_p90_ms")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("speed", help="inference speed of every architecture x size x runtime x threads x batch")
    p.add_argument("--models", default="", help="';'-separated MODEL specs (default: ARCH:SIZE:Tx2,Sx2 for every arch and size)")
    p.add_argument("--archs", default=DEFAULT_ARCHS)
    p.add_argument("--sizes", default="small,large")
    p.add_argument("--resolutions", default="128", help="comma-separated working resolutions: 128 (the paper), 64 (the -half variants)")
    p.add_argument("--runtimes", default="torch,ort-fp32,ort-int8", help="see prgflow.deploy.runtimes.RUNTIMES (add openvino-fp32,openvino-int8 or tflite if installed)")
    p.add_argument("--threads", default="1,0", help="comma-separated thread counts; 0 = all cores")
    p.add_argument("--batches", default="1,32")
    p.add_argument("--baselines", default="orb,fft", help="classical methods timed in the same run ('' for none)")
    p.add_argument("--isa", default="", help="e.g. native,avx2,sse4: PyTorch fp32 under restricted instruction sets")
    p.add_argument("--repeats", type=positive_int, default=7, help="timed rounds per row (default 7)")
    p.add_argument("--round-s", type=positive_float, default=0.15, help="seconds per timed round (default 0.15)")
    p.add_argument("--sweeps", metavar="PNG", default="", help="also run the VanillaNet1 PSx1 width/depth sweeps, plot here")
    add_json_option(p, "the machine, command and rows (and the sweeps)")
    p.add_argument("--csv", metavar="PATH", default="")
    p.add_argument("--workdir", default="", help="folder for exported graphs; existing ones are reused (default: a fresh temporary one)")
    p.add_argument("--markdown", metavar="PATH", default="", help="write the rows as a Markdown table")
    p.add_argument("--from-json", metavar="PATH", default="", help="re-render an earlier --json run (no measuring)")
    p.add_argument("--machine", default="", help="machine description (default: read from the CPU)")
    p.add_argument("--pipeline", action="store_true",
                   help="add a row of the flight pipeline: input frames/s of 'prgflow fly' (default estimator, default "
                        "flight) on one thread, timed by the pipeline itself")
    p.add_argument("--pipeline-duration", type=positive_float, default=None, metavar="S",
                   help="with --pipeline: cut the flight to S seconds (default: the whole flight)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from prgflow.deploy.speed import SpeedConfig, machine_name, rows_to_csv, rows_to_markdown, run_speed, shown_name
    from prgflow.io_utils import write_text_atomic

    check_outputs(args, files=("json", "csv", "markdown", "sweeps"), dirs=("workdir",))
    if args.sweeps:
        check_plot_path(args.sweeps, "--sweeps")
    if args.from_json:
        doc = _read_speed_json(args.from_json)
        text = rows_to_markdown(doc["rows"], doc["machine"])
        print(text)
        if args.markdown:
            write_text_atomic(args.markdown, text)
        write_json_result(args.json, doc)
        return 0

    cfg = _speed_config(args)
    cfg.machine = args.machine or machine_name()
    rows = run_speed(cfg)
    print(f"machine: {cfg.machine}")
    peaks = sorted({(r["threads"], r["sgemm_peak_gflops"]) for r in rows if "sgemm_peak_gflops" in r})
    if peaks:
        print("measured SGEMM peak (best of 5 1024^3 matmuls): " + ", ".join(f"{g:.1f} GFLOP/s on {t} thread(s)" for t, g in peaks))
    print(f"{'model':34} {'runtime':14} {'isa':6} {'thr':>3} {'batch':>5} {'pairs/s':>9} {'x ORB':>6} {'lat ms':>8} "
          f"{'p10-p90 ms':>15} {'GFLOP/s':>8} {'%peak':>6}")
    for r in rows:
        gf = f"{r['achieved_gflops']:8.1f}" if "achieved_gflops" in r else f"{'-':>8}"
        pf = r.get("peak_fraction")
        pct = f"{100 * pf:6.1f}" if pf is not None and pf == pf else f"{'-':>6}"
        xo = f"{r['x_orb']:6.2f}" if "x_orb" in r else f"{'-':>6}"
        print(f"{shown_name(r)[:34]:34} {r['runtime'][:14]:14} {r['isa']:6} {r['threads']:3d} {r['batch']:5d} {r['pairs_per_s']:9.0f} {xo} "
              f"{r['latency_ms']:8.3f} {r['latency_p10_ms']:7.3f}-{r['latency_p90_ms']:7.3f} {gf} {pct}")
    for r in rows:
        if "latency_before_ms" in r:
            print(f"{r['model']} at {r['threads']} thread(s): {r['latency_before_ms']:.3f} ms a pair before the networks, "
                  f"{r['latency_after_ms']:.3f} after (its row: the mean)")
        if r.get("kind") == "pipeline":
            stages = ", ".join(f"{k} {v:.2f}" for k, v in r["seconds_per_frame_ms"].items())
            print(f"pipeline: {r['frames_per_s']:.1f} input frames/s ({r['notes']}); ms per input frame: {stages}")
    doc = {"machine": cfg.machine, "command": "prgflow bench speed", "rows": rows}
    if args.sweeps:
        from prgflow.deploy.sweeps import plot_sweeps, run_sweeps

        sw = run_sweeps(("torch", "ort-fp32"), cfg.threads, repeats=args.repeats, round_s=args.round_s)
        plot_sweeps(sw, args.sweeps)
        doc["sweeps"] = sw
        print(f"sweeps: {len(sw)} points, plot {args.sweeps}")
    write_json_result(args.json, doc)
    if args.markdown:
        write_text_atomic(args.markdown, rows_to_markdown(rows, cfg.machine))
    if args.csv:
        write_text_atomic(args.csv, rows_to_csv(rows))
    return 0


def _speed_config(args: argparse.Namespace):
    """The options as a :class:`SpeedConfig`, every name and number checked (nothing is measured yet)."""
    from prgflow.cli.bench import check_estimators
    from prgflow.estimators.deploy_model import load_model
    from prgflow.deploy.runtimes import RUNTIMES
    from prgflow.deploy.speed import ISA_SETTINGS, SpeedConfig
    from prgflow.models import ARCHS
    from prgflow.models.zoo import PATCH_PX, check_resolution

    if args.models:  # warp configurations contain commas, so MODEL specs are separated by ';'
        models = tuple(m.strip() for m in args.models.split(";") if m.strip())
        if not models:
            raise InputError("--models: no MODEL spec given; e.g. --models 'resnet:small:Tx2,Sx2;vanilla4-t2s2-small'")
        for spec in models:  # an unknown model fails now, not after the others were timed
            load_model(spec)
    else:
        archs, sizes = name_list(args.archs), name_list(args.sizes)
        check_names("--archs", archs, ARCHS)
        check_names("--sizes", sizes, SIZES)
        res = [check_resolution(r) for r in int_list("--resolutions", args.resolutions, 1)]
        suffix = {r: "" if r == PATCH_PX else ":half" for r in res}  # ARCH:SIZE:WARPS[:half] (prgflow.deploy.loading)
        models = tuple(f"{a}:{s}:Tx2,Sx2{suffix[r]}" for r in res for s in sizes for a in archs)
    runtimes = name_list(args.runtimes)
    check_names("--runtimes", runtimes, RUNTIMES.names(), allow_empty=bool(name_list(args.baselines)))
    baselines = name_list(args.baselines)
    if baselines:
        check_estimators("--baselines", baselines)
    if args.pipeline_duration is not None:
        from prgflow.simulation import make_trajectory

        if not args.pipeline:
            raise InputError("--pipeline-duration needs --pipeline")
        full = make_trajectory("circle", seed=0).duration
        if args.pipeline_duration > full + 1e-9:
            raise InputError(f"--pipeline-duration must lie in (0, {full:.2f}] s (the circle flight), got {args.pipeline_duration}")
    isa = name_list(args.isa)
    check_names("--isa", isa, tuple(ISA_SETTINGS), allow_empty=True, kind="instruction-set setting")
    return SpeedConfig(models=models, runtimes=runtimes, threads=int_list("--threads", args.threads, 0),
                       batches=int_list("--batches", args.batches, 1), repeats=args.repeats, round_s=args.round_s,
                       baselines=baselines, isa_settings=isa, workdir=args.workdir, pipeline=args.pipeline,
                       pipeline_duration=args.pipeline_duration)


def _read_speed_json(path: str) -> dict:
    """An earlier ``--json`` run: ``{"machine": str, "rows": [dict, ...]}``, else :class:`DataError`."""
    import json

    check_input_file(path, "--from-json")
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DataError(f"--from-json {path}: not a JSON file ({err}); give the --json file of an earlier run") from None
    rows = doc.get("rows") if isinstance(doc, dict) else None
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows) or not isinstance(doc.get("machine"), str):
        raise DataError(f"--from-json {path}: not a 'prgflow bench speed --json' file (needs 'machine' and a list of 'rows')")
    for i, r in enumerate(rows):
        missing = [k for k in ROW_TEXT_KEYS + ROW_NUMBER_KEYS if k not in r]
        not_numbers = [k for k in ROW_NUMBER_KEYS + ("achieved_gflops", "sgemm_peak_gflops")
                       if k in r and (isinstance(r[k], bool) or not isinstance(r[k], (int, float)))]
        if missing or not_numbers:
            what = f"lacks {', '.join(missing)}" if missing else f"has no number in {', '.join(not_numbers)}"
            raise DataError(f"--from-json {path}: row {i} {what}; give the --json file of an earlier run")
    return doc
