"""Table writers: Markdown and CSV in the paper's layout, each of our columns beside the paper's.

Our numbers and the paper's never share a column: every metric has an "ours"
and a "paper" column.  Missing values print as "-" (Markdown) / empty (CSV).
"""

from __future__ import annotations

import math

from prgflow.experiments.spec import TableSpec
from prgflow.io_utils import write_text_atomic
from prgflow.table import Col, csv_text as table_csv, markdown_lines


def _fmt(digits: int = 2):
    """Numbers with ``digits`` decimals; NaN as "-" (missing), infinity as "inf"."""
    def fmt(v) -> str:
        if isinstance(v, float) and math.isnan(v):
            return "-"
        if isinstance(v, float) and math.isinf(v):
            return "inf"
        return f"{v:.{digits}f}"

    return fmt


def fail_sets(table: TableSpec) -> list[str]:
    return list(dict.fromkeys(c.set_label for c in table.columns if c.gamma))


def _pick(part: str, key: str):
    return lambda r: r[part].get(key)


def _columns(table: TableSpec) -> list[Col]:
    """Every metric twice: ours, then the paper's; the CSV names them by key."""
    cols = [Col("label", "Row", csv_header="row")]
    for c in table.columns:
        fmt = _fmt(3 if c.metric in ("flops_g", "params_m") else 2)
        cols += [Col(_pick(side, c.key), f"{c.header} {side}", fmt, csv_header=f"{c.key} {side}") for side in ("ours", "paper")]
    return cols


def _fail_columns(table: TableSpec) -> list[Col]:
    return [Col(_pick("fail", s), s, _fmt(), csv_header=f"fail {s} ours") for s in fail_sets(table)]


def markdown(table: TableSpec, rows: list[dict], header_lines: list[str]) -> str:
    lines = [f"## {table.name}: {table.title}", "", f"Paper caption: {table.caption}", ""] + header_lines + [""]
    lines += markdown_lines(rows, _columns(table))
    lines += ["", "Failure rate (share of pairs with E_scale + E_trans > 10 paper px), ours:", ""]
    lines += markdown_lines(rows, [Col("label", "Row"), *_fail_columns(table)])
    trained = [r for r in rows if r.get("train_loss")]
    if trained:
        lines += ["", "Training loss of each row's run (first and last logged window; the loss the run was trained with):", ""]
        lines += markdown_lines(trained, [Col("label", "Row"), Col(lambda r: r["train_loss"][0], "first", _fmt(4)),
                                          Col(lambda r: r["train_loss"][1], "last", _fmt(4))])
    if table.notes:
        lines += ["", f"Notes: {table.notes}"]
    return "\n".join(lines) + "\n"


def csv_text(table: TableSpec, rows: list[dict]) -> str:
    return table_csv(rows, [*_columns(table), *_fail_columns(table)])


def write_table(path_stem: str, table: TableSpec, rows: list[dict], header_lines: list[str]) -> tuple[str, str]:
    md, cs = f"{path_stem}.md", f"{path_stem}.csv"
    write_text_atomic(md, markdown(table, rows, header_lines))
    write_text_atomic(cs, csv_text(table, rows))
    return md, cs
