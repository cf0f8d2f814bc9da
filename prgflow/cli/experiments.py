"""``prgflow experiments TABLE``: train what a paper table needs, evaluate, write Markdown/CSV (and plots)."""

from __future__ import annotations

import argparse
import platform
import shlex

from prgflow.cli.options import add_json_option, check_outputs, positive_float, positive_int, write_json_result
from prgflow.errors import ConfigError


def _machine() -> str:
    import os

    import torch

    gpu = "no GPU" if not torch.cuda.is_available() else torch.cuda.get_device_name(0)
    return f"{os.cpu_count()}-core {platform.machine()} CPU, {gpu}"


def _run(args: argparse.Namespace) -> int:
    from prgflow.experiments.report import known_names, run_named
    from prgflow.experiments.runner import Budget

    if args.table == "list":
        print("\n".join(known_names()))
        write_json_result(args.json, {"tables": known_names()})
        return 0
    if args.table != "all" and args.table not in known_names():
        raise ConfigError(f"unknown table {args.table!r}; choose one of {', '.join(known_names())}, 'all' or 'list'")
    check_outputs(args, dirs=("runs_dir", "out"))
    budget = Budget(steps=args.budget_steps, batch_size=args.batch_size, lr=args.lr, source=args.source,
                    eval_pairs=args.eval_pairs, threads=args.threads, schedule=args.schedule,
                    detach_warps=args.detach_warps)
    command = (f"prgflow experiments {shlex.quote(args.table)} --budget-steps {args.budget_steps} --batch-size {args.batch_size} "
               f"--lr {args.lr:g} --schedule {args.schedule} --eval-pairs {args.eval_pairs} --source {shlex.quote(args.source)} "
               f"--threads {args.threads} --runs-dir {shlex.quote(args.runs_dir)} --out {shlex.quote(args.out)}"
               + (" --detach-warps" if args.detach_warps else "") + (" --no-train" if args.no_train else ""))
    names = known_names() if args.table == "all" else [args.table]
    train, failed = not args.no_train, {}
    if train and args.jobs > 1:
        from prgflow.experiments.parallel import runs_of, train_parallel
        from prgflow.experiments.report import tables_of

        failed = train_parallel(runs_of(tables_of(names)), budget, args.runs_dir, args.jobs)
        if failed:
            print(f"{len(failed)} run(s) failed; their cells read '-' (rerun the command to retry them):")
            for spec, err in failed.items():
                print(f"  {spec.describe()}: {err}")
            train = False
    tables = []
    for name in names:
        paths = run_named(name, budget, args.runs_dir, args.out, command, args.machine or _machine(), train=train)
        for path in paths:
            print(path)
        tables.append({"table": name, "files": paths, "rows": rows_written(paths)})
    write_json_result(args.json, {"command": command, "failed_runs": {spec.describe(): str(err) for spec, err in failed.items()},
                                  "tables": tables})
    return 0


def rows_written(paths: list[str]) -> list[dict] | dict:
    """The table as written: the CSV's rows (numbers as numbers, empty cells as None), or AccCombined's JSON document."""
    import csv
    import json

    for path in paths:
        if path.endswith(".csv"):
            with open(path, newline="", encoding="utf-8") as f:
                return [{k: _cell(v) for k, v in row.items()} for row in csv.DictReader(f)]
    for path in paths:
        if path.endswith(".json"):
            with open(path, encoding="utf-8") as f:
                return json.load(f)
    return []


def _cell(text: str) -> float | str | None:
    """A CSV cell of :mod:`prgflow.experiments.writers`: '' is a missing value, a number is a number, else the label."""
    if text == "":
        return None
    try:
        return float(text)
    except ValueError:
        return text


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    from prgflow.experiments.runner import Budget
    from prgflow.training.schedule import SCHEDULES

    d = Budget()
    p = subparsers.add_parser("experiments", help="reproduce a paper table (DiffWarping, DiffArchLarge, ..., AccCombined)")
    p.add_argument("table", help="table name, 'all', or 'list' to print the names")
    p.add_argument("--budget-steps", type=positive_int, default=d.steps, help=f"training steps per run (default {d.steps})")
    p.add_argument("--batch-size", type=positive_int, default=d.batch_size, help=f"pairs per step (default {d.batch_size}; the paper: 32)")
    p.add_argument("--lr", type=positive_float, default=d.lr, help=f"Adam learning rate (default {d.lr:g}, the paper's)")
    p.add_argument("--schedule", default=d.schedule, choices=SCHEDULES.names(),
                   help=f"learning-rate schedule (default {d.schedule}; warm-up: a tenth of the steps, at most 300)")
    p.add_argument("--jobs", type=positive_int, default=1,
                   help="train this many runs at once, one process each (default 1; each uses --threads threads)")
    p.add_argument("--eval-pairs", type=positive_int, default=d.eval_pairs, help=f"pairs per frozen set (default {d.eval_pairs}; full: 1000)")
    p.add_argument("--source", default=d.source, help=f"training images (default {d.source})")
    p.add_argument("--threads", type=positive_int, default=d.threads, help="torch threads (default 1)")
    p.add_argument("--runs-dir", default="runs/experiments", help="where runs are cached (default runs/experiments)")
    p.add_argument("--out", default="docs/results", help="where tables and plots go (default docs/results)")
    p.add_argument("--detach-warps", action="store_true",
                   help="stop each block's gradient at its input warp (TrainConfig.detach_warps; part of the run hash)")
    p.add_argument("--no-train", action="store_true", help="train nothing: write the table from the runs already done ('-' for the others)")
    p.add_argument("--machine", default="", help="machine description written beside the results")
    add_json_option(p, "each table's files and rows (for 'list': the table names)")
    p.set_defaults(func=_run)
