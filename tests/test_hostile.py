"""Hostile input on every surface: a clear one-line error or a correct result, nothing on disk lost.

The cases are tables in ``tests/hostile/cases_*.py`` (adding a case is one
line); the contract each case is held to is in ``tests/hostile/harness.py``.
"""

from __future__ import annotations

import importlib
import pkgutil

import pytest

import hostile
from hostile.harness import collect, run_case

_MODULES = [
    importlib.import_module(f"hostile.{info.name}")
    for info in pkgutil.iter_modules(hostile.__path__)
    if info.name.startswith("cases_")
]
CASES = collect(_MODULES)


def test_the_suite_is_large():
    assert len(CASES) >= 100, f"only {len(CASES)} hostile cases"


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_hostile(case, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    run_case(case, tmp_path)
