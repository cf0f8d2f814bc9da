"""Table writers: Markdown and CSV in the paper's layout, each of our columns beside the paper's.

Our numbers and the paper's never share a column: every metric has an "ours"
and a "paper" column.  Missing values print as "-" (Markdown) / empty (CSV).
"""

from __future__ import annotations

import csv
import io
import math

from prgflow.experiments.spec import TableSpec
from prgflow.io_utils import write_text_atomic


def _fmt(v, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return f"{v:.{digits}f}"


def fail_sets(table: TableSpec) -> list[str]:
    return list(dict.fromkeys(c.set_label for c in table.columns if c.gamma))


def markdown(table: TableSpec, rows: list[dict], header_lines: list[str]) -> str:
    heads = ["Row"]
    for c in table.columns:
        heads += [f"{c.header} ours", f"{c.header} paper"]
    lines = [f"## {table.name}: {table.title}", "", f"Paper caption: {table.caption}", ""] + header_lines + [""]
    lines.append("| " + " | ".join(heads) + " |")
    lines.append("|" + "---|" * len(heads))
    for r in rows:
        cells = [r["label"]]
        for c in table.columns:
            digits = 3 if c.metric in ("flops_g", "params_m") else 2
            cells += [_fmt(r["ours"].get(c.key), digits), _fmt(r["paper"].get(c.key), digits)]
        lines.append("| " + " | ".join(cells) + " |")
    sets = fail_sets(table)
    lines += ["", "Failure rate (share of pairs with E_scale + E_trans > 10 paper px), ours:", ""]
    lines.append("| Row | " + " | ".join(sets) + " |")
    lines.append("|" + "---|" * (len(sets) + 1))
    for r in rows:
        lines.append("| " + " | ".join([r["label"]] + [_fmt(r["fail"].get(s)) for s in sets]) + " |")
    trained = [r for r in rows if r.get("train_loss")]
    if trained:
        lines += ["", "Training loss of each row's run (first and last logged window; the loss the run was trained with):", ""]
        lines += ["| Row | first | last |", "|---|---|---|"]
        lines += [f"| {r['label']} | {_fmt(r['train_loss'][0], 4)} | {_fmt(r['train_loss'][1], 4)} |" for r in trained]
    if table.notes:
        lines += ["", f"Notes: {table.notes}"]
    return "\n".join(lines) + "\n"


def csv_text(table: TableSpec, rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    head = ["row"]
    for c in table.columns:
        head += [f"{c.key} ours", f"{c.key} paper"]
    head += [f"fail {s} ours" for s in fail_sets(table)]
    w.writerow(head)
    for r in rows:
        line = [r["label"]]
        for c in table.columns:
            line += [_csv(r["ours"].get(c.key)), _csv(r["paper"].get(c.key))]
        line += [_csv(r["fail"].get(s)) for s in fail_sets(table)]
        w.writerow(line)
    return buf.getvalue()


def _csv(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def write_table(path_stem: str, table: TableSpec, rows: list[dict], header_lines: list[str]) -> tuple[str, str]:
    md, cs = f"{path_stem}.md", f"{path_stem}.csv"
    write_text_atomic(md, markdown(table, rows, header_lines))
    write_text_atomic(cs, csv_text(table, rows))
    return md, cs
