"""Run a named table (or the AccCombined figure) and write it under an output folder."""

from __future__ import annotations

import logging
import os

from prgflow.errors import ConfigError
from prgflow.experiments.acc_combined import accuracy_rows, plot_acc_combined
from prgflow.experiments.runner import Budget, Runner
from prgflow.experiments.spec import TableSpec
from prgflow.experiments.tables import FIGURES, TABLES
from prgflow.experiments.writers import write_table
from prgflow.io_utils import write_json_atomic

log = logging.getLogger(__name__)


ACC_COMBINED_TABLES = (("small", "DiffArchSmall"), ("large", "DiffArchLarge"))  # Fig. AccCombined reads these


def known_names() -> list[str]:
    return TABLES.names() + list(FIGURES)


def tables_of(names: list[str]) -> list[TableSpec]:
    """The tables behind table or figure names (AccCombined reads DiffArchSmall and DiffArchLarge)."""
    out: list[TableSpec] = []
    for name in names:
        if name not in known_names():
            raise ConfigError(f"unknown table {name!r}; choose one of {', '.join(known_names())} or 'all'")
        for t in ([t for _, t in ACC_COMBINED_TABLES] if name == "AccCombined" else [name]):
            if TABLES.get(t) not in out:
                out.append(TABLES.get(t))
    return out


def header(budget: Budget, command: str, machine: str) -> list[str]:
    return [
        f"Command: `{command}`",
        f"Machine: {machine}.",
        f"Budget (ours): {budget.describe()}. Errors are medians in paper px (E_scale = |ds| x 90.5, E_trans = 64 |dt|).",
        "Paper columns are the paper's printed numbers (100 epochs on MS-COCO), for comparison only; "
        "at this budget ours are not expected to match them.",
    ]


def run_named(name: str, budget: Budget, runs_dir: str, out_dir: str, command: str, machine: str, train: bool = True) -> list[str]:
    """Train/evaluate what ``name`` needs (``train=False``: only what is done); return the paths written."""
    if name not in known_names():
        raise ConfigError(f"unknown table {name!r}; choose one of {', '.join(known_names())} or 'all'")
    runner = Runner(budget, runs_dir, train=train)
    lines = header(budget, command, machine)
    if not train:
        lines.append("Written with --no-train: cells of runs not done at this budget read '-' (not run).")
    if name == "AccCombined":
        data = {}
        for size, tname in ACC_COMBINED_TABLES:
            rows = runner.run_table(TABLES.get(tname))
            data[size] = {"ours": accuracy_rows(rows, "ours"), "paper": accuracy_rows(rows, "paper")}
        png = os.path.join(out_dir, "AccCombined.png")
        plot_acc_combined(data["small"], data["large"], png, f"{command} | {machine} | {budget.describe()}")
        js = os.path.join(out_dir, "AccCombined.json")
        write_json_atomic(js, {"command": command, "machine": machine, "budget": budget.describe(), **data})
        return [png, js]
    table = TABLES.get(name)
    rows = runner.run_table(table)
    return list(write_table(os.path.join(out_dir, name), table, rows, lines))
