"""``prgflow models``: parameters, MB and GFLOPs of every registered network."""

from __future__ import annotations

import argparse
import fnmatch

from prgflow.cli.options import add_json_option, check_outputs, write_json_result
from prgflow.errors import InputError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("models", help="list networks with size and FLOPs (or the shipped weights)")
    p.add_argument("--pretrained", action="store_true", help="list the shipped pretrained weights")
    p.add_argument("--pattern", default="*", help="glob over model names (e.g. 'resnet*')")
    add_json_option(p, "the rows")
    p.add_argument("--markdown", action="store_true", help="with --pretrained: print the README's Markdown table")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from prgflow.model_table import eval_by_set, model_rows, pretrained_rows

    if args.markdown and not args.pretrained:
        raise InputError("--markdown prints the table of shipped weights: give it with --pretrained")
    if args.markdown and (args.json or args.pattern != "*"):
        raise InputError("--markdown prints the README's whole table; --json and --pattern do not apply to it")
    check_outputs(args, files=("json",))
    if args.pretrained and args.markdown:
        from prgflow.model_table import pretrained_markdown

        print(pretrained_markdown())
        return 0
    if args.pretrained:
        installed = pretrained_rows()
        rows = [r for r in installed if fnmatch.fnmatch(r["name"], args.pattern)]
        if not installed:
            print("no pretrained weights are installed")
        elif not rows:
            raise InputError(f"--pattern {args.pattern!r} matches none of the shipped models; "
                             "prgflow models --pretrained lists them")
        for r in rows:
            ev = eval_by_set(r["eval"])  # the held-out photographs' rows, not the procedural ones
            g1 = ev.get("gamma1-clean", {})
            g2 = ev.get("gamma2-clean", {})
            print(f"{r['name']:32s} {r['arch']:12s} {r['size']:6s} {r['warps']:9s} trained {str(r['gamma']):8s} "
                  f"gamma1 {g1.get('e_scale', float('nan')):5.2f}/{g1.get('e_trans', float('nan')):5.2f}  "
                  f"gamma2 {g2.get('e_scale', float('nan')):5.2f}/{g2.get('e_trans', float('nan')):5.2f} px "
                  "(E_scale/E_trans, median, held-out photographs)")
    else:
        rows = model_rows(args.pattern)
        if not rows:
            raise InputError(f"--pattern {args.pattern!r} matches no registered network; prgflow models lists them")
        print("FLOPs: one multiply-add = 2 FLOPs, batch 1, convolutions + linear layers. MB = float32 weights, 10^6 bytes.")
        print(f"{'name':30s} {'params':>10s} {'MB':>6s} {'GFLOPs':>7s}   paper: {'params(M)':>9s} {'GFLOPs':>7s}")
        for r in rows:
            pp = "" if r["paper_params_m"] is None else f"{r['paper_params_m']:.2f}"
            pf = "" if r["paper_gflops"] is None else f"{r['paper_gflops']:.2f}"
            print(f"{r['name']:30s} {r['params']:10d} {r['mb']:6.2f} {r['gflops']:7.3f}   paper: {pp:>9s} {pf:>7s}")
    write_json_result(args.json, rows)
    return 0
