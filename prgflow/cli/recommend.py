"""``prgflow recommend``: the best network and board for a quadrotor (paper's rule, printed with reasons)."""

from __future__ import annotations

import argparse
import math

from prgflow.cli.options import (
    add_json_option,
    check_input_file,
    check_outputs,
    check_plot_path,
    nonneg_float,
    positive_float,
    write_json_result,
)
from prgflow.errors import DataError, InputError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("recommend", help="pick the network/board for a quadrotor: error <= 2.5 px, then maximum FPS")
    p.add_argument("--size", type=nonneg_float, default=0, help="quadrotor size in mm (budget from the paper's Table QuadConfig)")
    p.add_argument("--weight", type=nonneg_float, default=None, help="computer weight budget, g")
    p.add_argument("--volume", type=nonneg_float, default=None, help="computer volume budget, cm^3")
    p.add_argument("--power", type=nonneg_float, default=None, help="computer power budget, W")
    p.add_argument("--measured", default="", help="JSON of 'prgflow bench speed' (FPS measured here)")
    p.add_argument("--measured-board", default="this-cpu", help="board name for the measured FPS")
    p.add_argument("--fps", action="append", default=[], help="BOARD:MODEL[@RUNTIME]=FPS for boards we do not have (repeatable)")
    p.add_argument("--board-spec", action="append", default=[], help="NAME:weight=G,volume=CM3,power=W (repeatable)")
    p.add_argument("--errors", default="", help="CSV: model, avg_error or e_scale,e_trans (paper px)")
    p.add_argument("--error", action="append", default=[], help="MODEL[@RUNTIME]=PX (repeatable)")
    p.add_argument("--max-error", type=positive_float, default=2.5, help="largest average error allowed, paper px (default 2.5)")
    p.add_argument("--plot", default="", help="write a weight-vs-FPS bubble plot (radius ~ log volume) here")
    add_json_option(p, "the budget, the rule, the best combination and the ranked table")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from prgflow.swap.inputs import fps_from_speed_json, parse_board_spec, parse_fps, read_errors
    from prgflow.swap.recommend import Budget, budget_for_quadrotor, recommend
    from prgflow.swap.tables import BOARDS, board

    check_outputs(args, files=("plot", "json"))
    if args.plot:
        check_plot_path(args.plot, "--plot")
    for option, path in (("--measured", args.measured), ("--errors", args.errors)):
        if path:
            check_input_file(path, option)
    boards = dict(BOARDS)
    for spec in args.board_spec:
        b = parse_board_spec(spec)
        if not all(math.isfinite(v) and v >= 0 for v in (b.weight_g, b.volume_cm3, b.max_power_w)):
            raise InputError(f"--board-spec {spec!r}: weight, volume and power must be finite numbers >= 0")
        boards[b.name] = b
    entries = [parse_fps(t) for t in args.fps]
    for t, e in zip(args.fps, entries):
        if not (math.isfinite(e.fps) and e.fps > 0):
            raise InputError(f"--fps {t!r}: FPS must be a finite number > 0")
    if args.measured:
        entries += _read_file(fps_from_speed_json, "--measured", args.measured, args.measured_board)
    for e in entries:  # stacks such as nanopi+coral-usb
        if e.board not in boards:
            boards[e.board] = board(e.board, boards)
    errors = _read_file(read_errors, "--errors", args.errors) if args.errors else {}
    for t in args.error:
        try:
            k, v = t.rsplit("=", 1)
            errors[k.strip()] = float(v)
        except ValueError:
            raise InputError(f"cannot parse --error {t!r}; write MODEL[@RUNTIME]=PX") from None
    bad = [k for k, v in errors.items() if not (math.isfinite(v) and v >= 0)]
    if bad:
        raise InputError(f"error of {bad[0]!r} is {errors[bad[0]]}: errors must be finite numbers >= 0 (paper px)")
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
    write_json_result(args.json, recommendation_result(rec))
    return 0 if rec.best else 1


def recommendation_result(rec) -> dict:
    """What ``--json`` holds: the budget, the rule, the winner and every candidate, ranked as printed."""
    ranked = sorted(rec.candidates, key=lambda c: (not c.ok, -c.entry.fps))  # the order Recommendation.explain prints
    rows = [{"rank": i, **_candidate_row(c)} for i, c in enumerate(ranked, start=1)]
    b = rec.budget
    return {"budget": {"weight_g": b.weight_g, "volume_cm3": b.volume_cm3, "power_w": b.power_w, "reason": b.reason},
            "max_error_px": rec.max_error_px, "best": _candidate_row(rec.best) if rec.best else None, "candidates": rows}


def _candidate_row(c) -> dict:
    return {"board": c.board.name, "model": c.entry.model, "runtime": c.entry.runtime, "fps": c.entry.fps,
            "fps_source": c.entry.source, "avg_error_px": c.avg_error_px, "board_weight_g": c.board.weight_g,
            "board_volume_cm3": c.board.volume_cm3, "board_power_w": c.board.max_power_w, "ok": c.ok,
            "rejected": list(c.rejected)}


def _read_file(reader, option: str, path: str, *args):
    """``reader(path, *args)``, a malformed file reported as :class:`DataError` naming ``option`` and ``path``."""
    try:
        return reader(path, *args)
    except (KeyError, ValueError, TypeError, AttributeError) as err:  # a row without a field, a word for a number
        raise DataError(f"{option} {path}: malformed ({type(err).__name__}: {err}); see prgflow recommend --help") from None
