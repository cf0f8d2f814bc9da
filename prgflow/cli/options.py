"""Option checks shared by the subcommands: typed numbers for argparse, names and output paths before the work.

The ``type=`` functions below make argparse refuse a bad number while it parses
(``prgflow bench classical: error: argument --n: must be an integer >= 1, got
'-3'``), so no command starts work on a value it cannot use.  NaN and infinities
are refused by every float option.

:func:`check_outputs` runs at the start of a command: every output file or folder
it will write is checked now (:func:`prgflow.io_utils.ensure_writable_file`), so a
long run never ends in a traceback that loses its results.  Output files are
always replaced atomically (old version or new, never half), so writing over an
existing file is safe and the commands do so.

Every command has ``--json PATH`` (:func:`add_json_option`): its result as strict
JSON, written atomically, or to standard output for ``-`` (``--json`` alone
means the same).  :func:`json_output` (entered by :func:`prgflow.cli.main.main`
around the command) checks the path before the command starts and, for ``-``,
sends everything the command prints to standard error, so ``prgflow CMD --json
- | python -m json.tool`` reads the JSON alone; :func:`write_json_result`
writes the result.
"""

from __future__ import annotations

import argparse
import contextlib
import contextvars
import math
import os
import sys
from typing import Any, Callable, Iterable, Iterator, Sequence

from prgflow.errors import InputError
from prgflow.io_utils import dumps_strict, ensure_writable_dir, ensure_writable_file, write_json_atomic


def int_at_least(lo: int) -> Callable[[str], int]:
    """argparse type: an integer ``>= lo``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {text!r}") from None
        if value < lo:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {text!r}")
        return value

    parse.__name__ = f"integer >= {lo}"
    return parse


positive_int = int_at_least(1)
nonneg_int = int_at_least(0)


def float_in(lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False) -> Callable[[str], float]:
    """argparse type: a finite float in ``[lo, hi]`` (``(lo, hi]`` when ``lo_open``)."""
    bound = f"> {lo:g}" if lo_open else f">= {lo:g}"
    what = "a finite number" + ("" if lo == -math.inf else f" {bound}") + ("" if hi == math.inf else f" and <= {hi:g}")

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
        if not math.isfinite(value) or value < lo or (lo_open and value == lo) or value > hi:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return value

    parse.__name__ = what
    return parse


finite_float = float_in()
positive_float = float_in(0.0, lo_open=True)
nonneg_float = float_in(0.0)


def int_list(option: str, text: str, lo: int) -> tuple[int, ...]:
    """``"1,0,4"`` -> ``(1, 0, 4)``; every item an integer ``>= lo``, at least one."""
    items = [t.strip() for t in text.split(",") if t.strip()]
    try:
        values = tuple(int(t) for t in items)
    except ValueError:
        raise InputError(f"{option} {text!r}: give comma-separated integers, e.g. {option} 1,4") from None
    if not values:
        raise InputError(f"{option}: empty; give comma-separated integers, e.g. {option} 1,4")
    bad = [v for v in values if v < lo]
    if bad:
        raise InputError(f"{option} {text!r}: every value must be >= {lo}, got {bad[0]}")
    return values


def name_list(text: str) -> tuple[str, ...]:
    """``"a, b,,c"`` -> ``("a", "b", "c")``."""
    return tuple(t.strip() for t in text.split(",") if t.strip())


def check_names(option: str, names: Iterable[str], known: Sequence[str], allow_empty: bool = False, kind: str = "") -> None:
    """Raise :class:`InputError` naming ``option`` unless every name is in ``known`` (and, unless allowed, any is given).

    ``kind`` is what a name is ("runtime"); by default the option's word in the singular (``--runtimes``: runtime).
    """
    names = list(names)
    kind = kind or option.lstrip("-").removesuffix("s")
    if not names and not allow_empty:
        raise InputError(f"{option}: no {kind} given; choose from {', '.join(known)}")
    unknown = [n for n in names if n not in known]
    if unknown:
        raise InputError(f"{option}: unknown {kind} {', '.join(map(repr, unknown))}; choose from {', '.join(known)}")


def option_name(dest: str) -> str:
    """``"write_calibration"`` -> ``"--write-calibration"``."""
    return "--" + dest.replace("_", "-")


def check_outputs(args: argparse.Namespace, files: Sequence[str] = (), dirs: Sequence[str] = ()) -> None:
    """Check, before any work, the output files and folders named by the options ``files`` / ``dirs`` (argparse dests).

    Options left empty are skipped.  Two options naming one file are refused
    (the second write would replace the first).
    """
    seen: dict[str, str] = {}
    for dest in files:
        path = getattr(args, dest, None)
        if not path:
            continue
        ensure_writable_file(path, option_name(dest))
        key = os.path.realpath(path)
        if key in seen:
            raise InputError(f"{seen[key]} and {option_name(dest)} both name {path}; give each its own file")
        seen[key] = option_name(dest)
    for dest in dirs:
        path = getattr(args, dest, None)
        if path:
            ensure_writable_dir(path, option_name(dest))


PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")


def check_plot_path(path: str, option: str) -> None:
    """Raise :class:`InputError` unless ``path`` ends in a format the plots can be written in (the suffix picks it)."""
    if os.path.splitext(path)[1].lower() not in PLOT_SUFFIXES:
        raise InputError(f"{option} {path}: a plot is written as {', '.join(PLOT_SUFFIXES)} (chosen by the suffix); "
                         "name the file e.g. plot.png")


def check_input_file(path: str, option: str) -> None:
    """Raise :class:`InputError` unless ``path`` is an existing, readable file."""
    if not os.path.exists(path):
        raise InputError(f"{option} {path}: no such file; check the path")
    if os.path.isdir(path):
        raise InputError(f"{option} {path}: is a folder; give a file")
    if not os.access(path, os.R_OK):
        raise InputError(f"{option} {path}: file is not readable; check its permissions")


STDOUT = "-"  # the --json PATH that means standard output

# the standard output a ``--json -`` result goes to while json_output() sends the printed text to stderr
_json_stream: contextvars.ContextVar[Any] = contextvars.ContextVar("prgflow_json_stream", default=None)


def add_json_option(parser: argparse.ArgumentParser, what: str) -> None:
    """``--json [PATH]``: write ``what`` (e.g. "the rows") as JSON to PATH; ``-`` or no PATH: standard output."""
    parser.add_argument("--json", nargs="?", const=STDOUT, default=None, metavar="PATH",
                        help=f"write {what} as JSON to PATH (- or no PATH: standard output, and the printed "
                             "text goes to standard error)")


@contextlib.contextmanager
def json_output(args: argparse.Namespace) -> Iterator[None]:
    """Run a command: its ``--json`` path checked first; for ``-``, what it prints goes to standard error.

    The JSON itself (:func:`write_json_result`) still goes to standard output, so it is all that is there.
    """
    path = getattr(args, "json", None)
    if path is None:
        yield
        return
    ensure_writable_file(path, "--json")
    if path != STDOUT:
        yield
        return
    token = _json_stream.set(sys.stdout)
    try:
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        _json_stream.reset(token)


def write_json_result(path: str | None, obj: Any) -> None:
    """``obj`` as strict JSON (NaN / infinities: null): to ``path`` atomically, to standard output for ``-``.

    No ``path`` (``--json`` not given): nothing is written.
    """
    if not path:
        return
    if path != STDOUT:
        write_json_atomic(path, obj)
        return
    stream = _json_stream.get() or sys.stdout
    stream.write(dumps_strict(obj, indent=2) + "\n")
    stream.flush()
