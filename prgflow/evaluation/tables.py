"""Markdown and JSON writers for benchmark tables, with the paper's numbers beside ours.

The paper's Table "TradMethods" comes from :mod:`prgflow.paper` (in-domain
gamma1 only; the paper has no gamma2 column).  It is only ever shown in
columns headed "paper", never mixed with measured numbers.

JSON: a list of rows (``BenchRow.as_dict()``), one per method x gamma x DA;
non-finite numbers (a median that is a failure) are written as ``null``.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

from prgflow.evaluation.classical import BenchRow
from prgflow.io_utils import write_json_atomic, write_text_atomic
from prgflow.paper import paper_rows, paper_table
from prgflow.table import Col, markdown_lines

PAPER_TABLE = "TradMethods"  # its rows are keyed by method, its columns are gamma1 only


def _json_safe(v: Any) -> Any:
    return None if isinstance(v, float) and not math.isfinite(v) else v


def rows_to_json(rows: Sequence[BenchRow]) -> list[dict]:
    return [{k: _json_safe(v) for k, v in r.as_dict().items()} for r in rows]


def write_rows_json(path: str, rows: Sequence[BenchRow]) -> None:
    write_json_atomic(path, rows_to_json(rows))


def _num(digits: int = 1):
    """Measured or printed numbers: ``digits`` decimals; a non-finite median (no estimate) is "fail"."""
    return lambda v: f"{v:.{digits}f}" if math.isfinite(v) else "fail"


def _pct(v: float) -> str:
    return f"{100 * v:.1f} %"


def _of(which: str, key: str):
    """The value ``key`` of a method's clean / DA row (None when the row is missing)."""
    return lambda m: None if m[which] is None else getattr(m[which], key)


def _mean_ms(m: dict) -> float:
    ms = [r.ms_per_pair for r in (m["clean"], m["da"]) if r is not None]
    return sum(ms) / len(ms)


OURS_COLUMNS = (
    Col("label", "Method"),
    Col(_of("clean", "e_scale"), "E_scale", _num(), "--"), Col(_of("clean", "e_trans"), "E_trans", _num(), "--"),
    Col(_of("da", "e_scale"), "E_scale (DA)", _num(), "--"), Col(_of("da", "e_trans"), "E_trans (DA)", _num(), "--"),
    Col(_mean_ms, "ms/pair", _num(2), "--"),
    Col(_of("clean", "failure_rate"), "failures", _pct, "--"), Col(_of("da", "failure_rate"), "failures (DA)", _pct, "--"),
)
PAPER_KEYS = (("e_scale/gamma1", "paper E_scale"), ("e_trans/gamma1", "paper E_trans"),
              ("e_scale/gamma1/da", "paper E_scale (DA)"), ("e_trans/gamma1/da", "paper E_trans (DA)"),
              ("ms_per_pair", "paper ms"))
PAPER_COLUMNS = tuple(Col(lambda m, k=k: (m["paper"] or {}).get(k), header, _num(), "--") for k, header in PAPER_KEYS)


def _label(r: BenchRow) -> str:
    label = r.paper_name or (r.method.upper() if r.method.isalpha() else f"`{r.method}`")  # ECC; `resnet4-t2s2-large+lk`
    label += " (*)" if r.substitute else ""
    return label + ("" if r.paper_name else " (extra)")


def trad_methods_markdown(rows: Sequence[BenchRow], header: Sequence[str] = ()) -> str:
    """The paper's TradMethods layout, one table per gamma, paper columns beside ours."""
    paper, paper_values = paper_table(PAPER_TABLE), paper_rows(PAPER_TABLE)
    out: list[str] = list(header)
    gammas = list(dict.fromkeys(r.gamma for r in rows))
    methods = list(dict.fromkeys(r.method for r in rows))
    by_key = {(r.method, r.gamma, r.da): r for r in rows}
    for gamma in gammas:
        with_paper = all(c == "ms_per_pair" or f"/{gamma}" in c for c in paper.columns)
        n = next(r.n for r in rows if r.gamma == gamma)
        out += ["", f"### {gamma} (n = {n} pairs per set)", ""]
        table = []
        for m in methods:
            clean, da = by_key.get((m, gamma, False)), by_key.get((m, gamma, True))
            if clean or da:
                table.append({"label": _label(clean or da), "clean": clean, "da": da, "paper": paper_values.get(m)})
        out += markdown_lines(table, OURS_COLUMNS + (PAPER_COLUMNS if with_paper else ()))
    out += ["", "What runs for each method:", ""]
    seen = {}
    for r in rows:
        seen.setdefault(r.method, r)
    for m, r in seen.items():
        sub = f" **Stand-in:** {r.substitute}." if r.substitute else ""
        out.append(f"- `{m}`: {r.algorithm}.{sub}")
    threshold = rows[0].failure_threshold_px if rows else float("nan")
    out += [
        "",
        "E_scale, E_trans: medians in paper px (E_scale = |ds| x 90.5, E_trans = 64 |dt|); "
        "`fail` = the median pair has no estimate. "
        f"Failures: share of pairs with E_scale + E_trans > {threshold:g} paper px or no estimate. "
        "ms/pair: CPU time of one thread, mean of the clean and DA sets. (*) = the paper's method is unavailable, a stand-in ran. "
        f"Paper columns: {paper.source}, {paper.units}; copied, not measured here.",
        "",
    ]
    return "\n".join(out)


def write_markdown(path: str, text: str) -> None:
    write_text_atomic(path, text)
