"""``prgflow bench speed``: latency / FPS per architecture x size x runtime x threads x batch."""

from __future__ import annotations

import argparse

DEFAULT_ARCHS = "vanilla,resnet,squeezenet,mobilenet,shufflenet"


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
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--round-s", type=float, default=0.15)
    p.add_argument("--sweeps", metavar="PNG", default="", help="also run the VanillaNet1 PSx1 width/depth sweeps, plot here")
    p.add_argument("--json", metavar="PATH", default="")
    p.add_argument("--csv", metavar="PATH", default="")
    p.add_argument("--workdir", default="", help="folder for exported graphs; existing ones are reused (default: a fresh temporary one)")
    p.add_argument("--markdown", metavar="PATH", default="", help="write the rows as a Markdown table")
    p.add_argument("--from-json", metavar="PATH", default="", help="re-render an earlier --json run (no measuring)")
    p.add_argument("--machine", default="", help="machine description (default: read from the CPU)")
    p.set_defaults(func=run)


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(t) for t in text.split(",") if t.strip())


def _names(text: str) -> tuple[str, ...]:
    return tuple(t.strip() for t in text.split(",") if t.strip())


def run(args: argparse.Namespace) -> int:
    from prgflow.deploy.speed import SpeedConfig, machine_name, rows_to_csv, rows_to_markdown, run_speed
    from prgflow.io_utils import write_json_atomic, write_text_atomic

    if args.from_json:
        import json

        with open(args.from_json, encoding="utf-8") as f:
            doc = json.load(f)
        text = rows_to_markdown(doc["rows"], doc["machine"])
        print(text)
        if args.markdown:
            write_text_atomic(args.markdown, text)
        return 0

    if args.models:  # warp configurations contain commas, so MODEL specs are separated by ';'
        models = tuple(m.strip() for m in args.models.split(";") if m.strip())
    else:
        from prgflow.models.zoo import PATCH_PX, check_resolution

        res = [check_resolution(r) for r in _ints(args.resolutions)] or [PATCH_PX]
        suffix = {r: "" if r == PATCH_PX else ":half" for r in res}  # ARCH:SIZE:WARPS[:half] (prgflow.deploy.loading)
        models = tuple(f"{a}:{s}:Tx2,Sx2{suffix[r]}" for r in res for s in _names(args.sizes) for a in _names(args.archs))
    machine = args.machine or machine_name()
    cfg = SpeedConfig(models=models, runtimes=_names(args.runtimes), threads=_ints(args.threads), batches=_ints(args.batches),
                      repeats=args.repeats, round_s=args.round_s, baselines=_names(args.baselines), isa_settings=_names(args.isa),
                      machine=machine, workdir=args.workdir)
    rows = run_speed(cfg)
    print(f"machine: {machine}")
    print(f"{'model':28} {'runtime':14} {'isa':6} {'thr':>3} {'batch':>5} {'pairs/s':>9} {'lat ms':>8} {'p10-p90 ms':>15} {'GFLOP/s':>8}")
    for r in rows:
        gf = f"{r['achieved_gflops']:8.1f}" if "achieved_gflops" in r else f"{'-':>8}"
        print(f"{r['model']:28} {r['runtime'][:14]:14} {r['isa']:6} {r['threads']:3d} {r['batch']:5d} {r['pairs_per_s']:9.0f} "
              f"{r['latency_ms']:8.3f} {r['latency_p10_ms']:7.3f}-{r['latency_p90_ms']:7.3f} {gf}")
    doc = {"machine": machine, "command": "prgflow bench speed", "rows": rows}
    if args.sweeps:
        from prgflow.deploy.sweeps import plot_sweeps, run_sweeps

        sw = run_sweeps(("torch", "ort-fp32"), cfg.threads, repeats=args.repeats, round_s=args.round_s)
        plot_sweeps(sw, args.sweeps)
        doc["sweeps"] = sw
        print(f"sweeps: {len(sw)} points, plot {args.sweeps}")
    if args.json:
        write_json_atomic(args.json, doc)
    if args.markdown:
        write_text_atomic(args.markdown, rows_to_markdown(rows, machine))
    if args.csv:
        write_text_atomic(args.csv, rows_to_csv(rows))
    return 0
