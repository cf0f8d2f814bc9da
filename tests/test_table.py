"""The one table writer (prgflow.table): Markdown, CSV and text from rows and column specs."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass

from prgflow.table import Col, csv_cell, csv_text, markdown, markdown_lines, percent, text_lines, yes_no


@dataclass(frozen=True)
class Row:
    set: str
    e_scale: float | None
    ok: bool


ROWS = [{"set": "gamma1-clean", "e_scale": 0.649, "ok": True}, {"set": "gamma2-da", "e_scale": None, "ok": False}]
COLS = (Col("set", "set"), Col("e_scale", "E_scale", ".2f"), Col("ok", "within limit", yes_no))


def test_markdown_of_dicts_and_dataclasses_is_the_same() -> None:
    expected = ["| set | E_scale | within limit |", "|---|---|---|", "| gamma1-clean | 0.65 | yes |", "| gamma2-da | - | no |"]
    assert markdown_lines(ROWS, COLS) == expected
    assert markdown([Row(**r) for r in ROWS], COLS) == "\n".join(expected)


def test_functions_format_specs_and_missing_text() -> None:
    cols = (Col(lambda r: r["e_scale"] and 2 * r["e_scale"], "twice", "+.1f", missing="--"), Col("e_scale", "share", percent()))
    assert markdown_lines(ROWS[:1], cols)[2] == "| +1.3 | 64.9 % |"
    assert markdown_lines(ROWS[1:], cols)[2] == "| -- | - |"


def test_csv_round_trips_the_raw_values() -> None:
    text = csv_text(ROWS, COLS + (Col(lambda r: "a, b", "quoted", csv_header="q"),))
    parsed = list(csv.DictReader(io.StringIO(text)))
    assert list(parsed[0]) == ["set", "e_scale", "ok", "q"]  # a named column's CSV name is its key
    assert parsed[0] == {"set": "gamma1-clean", "e_scale": "0.649", "ok": "True", "q": "a, b"}
    assert parsed[1]["e_scale"] == ""  # missing
    assert csv_cell(float("nan")) == "" and csv_cell(1 / 3) == "0.333333" and csv_cell(float("inf")) == "inf"


def test_text_tables_pad_header_and_cells_alike() -> None:
    cols = (Col("set", "set", width=13), Col("e_scale", "E_scale", ".2f", width=7, align=">"))
    assert text_lines(ROWS, cols) == ["set           E_scale", "gamma1-clean     0.65", "gamma2-da           -"]
