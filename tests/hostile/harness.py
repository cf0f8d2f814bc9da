"""The hostile-input harness: one :class:`Case` a row, run the same way for every surface.

A case either drives the command line (``run`` is an argv tuple for ``prgflow``,
run in-process, with ``{tmp}`` replaced by the case's own empty folder) or the
Python API (``run`` is a callable given that folder).  ``setup`` writes the
case's inputs first.  What the harness asserts for every case:

- ``expect="error"``: the CLI exits non-zero and its stderr ends in one line
  ``prgflow ...: error: ...``; the API raises a :class:`prgflow.errors.PRGFlowError`
  (nothing else) whose message is one line.  ``match`` (a regular expression,
  searched case-insensitively) must be found in that line: it names the input.
- ``expect="ok"``: exit status 0 / no exception, and ``check`` (if given)
  asserts the result is correct.
- Never a traceback on either stream.
- Every file that existed after ``setup`` is byte-identical afterwards (its
  mode too), unless its path relative to the folder matches one of ``may_change``
  (glob patterns).  So no case may lose or damage what was already on disk.
"""

from __future__ import annotations

import contextlib
import fnmatch
import hashlib
import io
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from prgflow.errors import PRGFlowError


@dataclass
class Outcome:
    """What one case produced: exit status and streams (CLI) or value / error (API)."""

    rc: int | None = None
    stdout: str = ""
    stderr: str = ""
    value: Any = None
    error: BaseException | None = None


@dataclass(frozen=True)
class Case:
    id: str
    surface: str
    run: Sequence[str] | Callable[[Path], Any]
    setup: Callable[[Path], None] | None = None
    expect: str = "error"  # "error" or "ok"
    match: str | None = None
    check: Callable[[Path, Outcome], None] | None = None
    may_change: tuple[str, ...] = field(default_factory=tuple)


def snapshot(root: Path) -> dict[str, tuple[str, int]]:
    """Path (relative) -> (sha256, mode) of every regular file under ``root``."""
    out: dict[str, tuple[str, int]] = {}
    for path in sorted(root.rglob("*")):
        if path.is_file() and not path.is_symlink():
            out[str(path.relative_to(root))] = (hashlib.sha256(path.read_bytes()).hexdigest(), path.stat().st_mode)
    return out


def run_cli(argv: Sequence[str]) -> Outcome:
    """Run ``prgflow ARGV`` in this process, capturing both streams and the exit status."""
    from prgflow.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    outcome = Outcome()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            outcome.rc = int(main(list(argv)) or 0)
        except SystemExit as exc:  # argparse's own usage errors
            code = exc.code
            outcome.rc = code if isinstance(code, int) else (0 if code is None else 2)
        except BaseException as exc:  # noqa: BLE001 - an escaped exception is a traceback for the user
            outcome.error = exc
    outcome.stdout, outcome.stderr = out.getvalue(), err.getvalue()
    return outcome


def run_api(fn: Callable[[Path], Any], tmp: Path) -> Outcome:
    outcome = Outcome()
    try:
        outcome.value = fn(tmp)
    except BaseException as exc:  # noqa: BLE001
        outcome.error = exc
    return outcome


def _last_line(text: str) -> str:
    lines = [ln for ln in text.splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def run_case(case: Case, tmp: Path) -> Outcome:
    """Run one case in ``tmp`` (already the working directory) and assert the contract above."""
    assert case.expect in ("error", "ok"), f"{case.id}: expect must be 'error' or 'ok'"
    if case.setup is not None:
        case.setup(tmp)
    before = snapshot(tmp)
    if callable(case.run):
        outcome = run_api(case.run, tmp)
    else:
        outcome = run_cli([str(a).replace("{tmp}", str(tmp)) for a in case.run])

    for stream in (outcome.stdout, outcome.stderr):
        assert "Traceback (most recent call last)" not in stream, f"{case.id}: traceback shown:\n{stream[-2000:]}"
    if callable(case.run):
        err = outcome.error
        if case.expect == "error":
            assert err is not None, f"{case.id}: expected an error, got {outcome.value!r}"
            assert isinstance(err, PRGFlowError), f"{case.id}: raw {type(err).__name__}: {err}"
            message = str(err)
            assert message and "\n" not in message.strip(), f"{case.id}: message is not one line: {message!r}"
            if case.match:
                assert re.search(case.match, message, re.I), f"{case.id}: {message!r} does not match {case.match!r}"
        else:
            assert err is None, f"{case.id}: unexpected {type(err).__name__}: {err}"
    else:
        assert outcome.error is None, f"{case.id}: exception escaped the CLI: {type(outcome.error).__name__}: {outcome.error}"
        if case.expect == "error":
            assert outcome.rc not in (0, None), f"{case.id}: exit 0 on bad input; stdout {outcome.stdout[-500:]!r}"
            line = _last_line(outcome.stderr)
            assert re.match(r"^(prgflow|usage)", line) or "error" in line, f"{case.id}: no error line: {outcome.stderr[-1000:]!r}"
            if case.match:
                assert re.search(case.match, line, re.I), f"{case.id}: {line!r} does not match {case.match!r}"
        else:
            assert outcome.rc == 0, f"{case.id}: exit {outcome.rc}: {outcome.stderr[-1500:]}"

    after = snapshot(tmp)
    for rel, (digest, mode) in before.items():
        if any(fnmatch.fnmatch(rel, pat) for pat in case.may_change):
            continue
        assert rel in after, f"{case.id}: {rel} was deleted"
        assert after[rel][0] == digest, f"{case.id}: {rel} was changed"
        assert after[rel][1] == mode, f"{case.id}: {rel} changed mode"
    if case.check is not None:
        case.check(tmp, outcome)
    return outcome


def usage_error_line(outcome: Outcome) -> str:
    return _last_line(outcome.stderr)


def collect(modules: Sequence[Any]) -> list[Case]:
    """Every ``CASES`` of the given modules, ids checked unique."""
    cases: list[Case] = []
    for mod in modules:
        cases.extend(getattr(mod, "CASES"))
    ids = [c.id for c in cases]
    dupes = {i for i in ids if ids.count(i) > 1}
    assert not dupes, f"duplicate hostile case ids: {sorted(dupes)}"
    return cases


def tree_files(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())


def env_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
