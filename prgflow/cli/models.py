"""``prgflow models``: parameters, MB and GFLOPs of every registered network."""

from __future__ import annotations

import argparse
import json

from prgflow.io_utils import write_json_atomic


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("models", help="list networks with size and FLOPs (or the shipped weights)")
    p.add_argument("--pretrained", action="store_true", help="list the shipped pretrained weights")
    p.add_argument("--pattern", default="*", help="glob over model names")
    p.add_argument("--json", metavar="PATH", help="write the rows as JSON")
    p.add_argument("--markdown", action="store_true", help="with --pretrained: print the README's Markdown table")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from prgflow.model_table import eval_by_set, model_rows, pretrained_rows

    if args.pretrained and args.markdown:
        from prgflow.model_table import pretrained_markdown

        print(pretrained_markdown())
        return 0
    if args.pretrained:
        rows = pretrained_rows()
        if not rows:
            print("no pretrained weights are installed")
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
        print("FLOPs: one multiply-add = 2 FLOPs, batch 1, convolutions + linear layers. MB = float32 weights, 10^6 bytes.")
        print(f"{'name':30s} {'params':>10s} {'MB':>6s} {'GFLOPs':>7s}   paper: {'params(M)':>9s} {'GFLOPs':>7s}")
        for r in rows:
            pp = "" if r["paper_params_m"] is None else f"{r['paper_params_m']:.2f}"
            pf = "" if r["paper_gflops"] is None else f"{r['paper_gflops']:.2f}"
            print(f"{r['name']:30s} {r['params']:10d} {r['mb']:6.2f} {r['gflops']:7.3f}   paper: {pp:>9s} {pf:>7s}")
    if args.json:
        write_json_atomic(args.json, rows)
    return 0
