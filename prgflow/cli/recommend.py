"""``prgflow recommend``: the best network and board for a quadrotor (paper's rule, printed with reasons)."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("recommend", help="pick the network/board for a quadrotor: error <= 2.5 px, then maximum FPS")
    p.add_argument("--size", type=float, default=0, help="quadrotor size in mm (budget from the paper's Table QuadConfig)")
    p.add_argument("--weight", type=float, default=None, help="computer weight budget, g")
    p.add_argument("--volume", type=float, default=None, help="computer volume budget, cm^3")
    p.add_argument("--power", type=float, default=None, help="computer power budget, W")
    p.add_argument("--measured", default="", help="JSON of 'prgflow bench speed' (FPS measured here)")
    p.add_argument("--measured-board", default="this-cpu", help="board name for the measured FPS")
    p.add_argument("--fps", action="append", default=[], help="BOARD:MODEL[@RUNTIME]=FPS for boards we do not have (repeatable)")
    p.add_argument("--board-spec", action="append", default=[], help="NAME:weight=G,volume=CM3,power=W (repeatable)")
    p.add_argument("--errors", default="", help="CSV: model, avg_error or e_scale,e_trans (paper px)")
    p.add_argument("--error", action="append", default=[], help="MODEL[@RUNTIME]=PX (repeatable)")
    p.add_argument("--max-error", type=float, default=2.5)
    p.add_argument("--plot", default="", help="write a weight-vs-FPS bubble plot (radius ~ log volume) here")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from prgflow.errors import InputError
    from prgflow.swap.inputs import fps_from_speed_json, parse_board_spec, parse_fps, read_errors
    from prgflow.swap.recommend import Budget, budget_for_quadrotor, recommend
    from prgflow.swap.tables import BOARDS, board

    boards = dict(BOARDS)
    for spec in args.board_spec:
        b = parse_board_spec(spec)
        boards[b.name] = b
    entries = [parse_fps(t) for t in args.fps]
    if args.measured:
        entries += fps_from_speed_json(args.measured, args.measured_board)
    for e in entries:  # stacks such as nanopi+coral-usb
        if e.board not in boards:
            boards[e.board] = board(e.board, boards)
    errors = read_errors(args.errors) if args.errors else {}
    for t in args.error:
        try:
            k, v = t.rsplit("=", 1)
            errors[k.strip()] = float(v)
        except ValueError:
            raise InputError(f"cannot parse --error {t!r}; write MODEL[@RUNTIME]=PX") from None
    base = budget_for_quadrotor(args.size) if args.size else Budget()
    budget = Budget(args.weight if args.weight is not None else base.weight_g,
                    args.volume if args.volume is not None else base.volume_cm3,
                    args.power if args.power is not None else base.power_w,
                    base.reason if args.size else "given")
    rec = recommend(budget, entries, boards, errors, args.max_error)
    print("\n".join(rec.explain()))
    if args.plot:
        from prgflow.swap.plots import plot_weight_vs_fps

        plot_weight_vs_fps(entries, boards, args.plot)
    return 0 if rec.best else 1
