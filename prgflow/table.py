"""The one table writer: rows and column specs in, Markdown, CSV or aligned text out.

    >>> cols = (Col("set", "set"), Col("e_scale", "E_scale", ".2f"), Col("ok", "within limit", yes_no))
    >>> markdown([{"set": "gamma1-clean", "e_scale": 0.649, "ok": True}], cols)
    '| set | E_scale | within limit |\\n|---|---|---|\\n| gamma1-clean | 0.65 | yes |'

A row is a mapping or any object with attributes (a dataclass); a column reads it by key (or attribute)
or by a function of the row, and formats the value with a format spec (``".2f"``, ``"+.2f"``) or a
function.  ``None`` prints as the column's ``missing`` text.  Presentation only: no files (write the
text with :mod:`prgflow.io_utils`).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Sequence, Union

Getter = Union[str, Callable[[Any], Any]]
Formatter = Union[str, Callable[[Any], str]]


@dataclass(frozen=True)
class Col:
    """One column: where its value comes from, its header, how it prints.

    ``key``: a row's key / attribute name, or a function of the row.  ``fmt``: a format spec applied to
    the value (``""``: ``str``), or a function value -> text.  ``missing``: the text of ``None``.
    ``width`` / ``align`` (``"<"``, ``">"``): text tables only (the header is aligned as the cells).
    ``csv_header``: the CSV column name (default: the key when it is a name, else the header).
    """

    key: Getter
    header: str
    fmt: Formatter = ""
    missing: str = "-"
    width: int = 0
    align: str = "<"
    csv_header: str = ""

    def value(self, row: Any) -> Any:
        if callable(self.key):
            return self.key(row)
        if isinstance(row, dict):
            return row.get(self.key)
        return getattr(row, self.key, None)

    def text(self, row: Any) -> str:
        v = self.value(row)
        if v is None:
            return self.missing
        if callable(self.fmt):
            return self.fmt(v)
        return format(v, self.fmt) if self.fmt else str(v)

    @property
    def csv_name(self) -> str:
        return self.csv_header or (self.key if isinstance(self.key, str) else self.header)


def markdown_lines(rows: Iterable[Any], cols: Sequence[Col]) -> list[str]:
    """A Markdown table as lines: the header, the ``|---|`` rule, one line per row."""
    out = ["| " + " | ".join(c.header for c in cols) + " |", "|" + "---|" * len(cols)]
    out += ["| " + " | ".join(c.text(r) for c in cols) + " |" for r in rows]
    return out


def markdown(rows: Iterable[Any], cols: Sequence[Col]) -> str:
    return "\n".join(markdown_lines(rows, cols))


def text_lines(rows: Iterable[Any], cols: Sequence[Col], sep: str = " ") -> list[str]:
    """An aligned plain-text table as lines: the header, then one line per row (each cell padded to ``width``)."""
    def line(cells: Iterable[tuple[Col, str]]) -> str:
        return sep.join(f"{t:{c.align}{c.width}}" for c, t in cells)

    return [line((c, c.header) for c in cols)] + [line((c, c.text(r)) for c in cols) for r in rows]


def csv_cell(v: Any, float_fmt: str = ".6g") -> str:
    """A CSV cell: ``None`` and NaN empty, a float by ``float_fmt``, anything else as ``str``."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return format(v, float_fmt) if isinstance(v, float) else str(v)


def csv_text(rows: Iterable[Any], cols: Sequence[Col], float_fmt: str = ".6g") -> str:
    """A CSV table of the columns' raw values (:func:`csv_cell`), headed by their CSV names."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow([c.csv_name for c in cols])
    for r in rows:
        w.writerow([csv_cell(c.value(r), float_fmt) for c in cols])
    return buf.getvalue()


def yes_no(v: Any) -> str:
    return "yes" if v else "no"


def percent(digits: int = 1, space: bool = True) -> Callable[[float], str]:
    """A formatter of shares as percentages: ``0.125 -> "12.5 %"``."""
    return lambda v: f"{100 * v:.{digits}f}{' ' if space else ''}%"
