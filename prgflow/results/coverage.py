"""Which files of ``docs/results`` no registry entry accounts for, and which entries' files are missing."""

from __future__ import annotations

import os
from typing import Sequence

from prgflow.results.entry import Entry
from prgflow.results.registry import NOT_RESULTS

RESULTS_DIR = "docs/results"


def files_under(root: str, folder: str = RESULTS_DIR) -> list[str]:
    """Every file under ``root/folder``, as sorted repository-relative paths with ``/``."""
    found = []
    for directory, dirs, names in os.walk(os.path.join(root, folder)):
        dirs.sort()
        for name in names:
            rel = os.path.relpath(os.path.join(directory, name), root)
            found.append(rel.replace(os.sep, "/"))
    return sorted(found)


def uncovered(root: str, entries: Sequence[Entry]) -> list[str]:
    """Files of ``docs/results`` that are neither an entry's output or page nor one of :data:`NOT_RESULTS`."""
    covered = {f for e in entries for f in e.files} | set(NOT_RESULTS)
    return [f for f in files_under(root) if f not in covered and not os.path.basename(f).startswith(".tmp-")]


def missing(root: str, entries: Sequence[Entry]) -> list[tuple[str, str]]:
    """``(entry, path)`` for each file an entry accounts for that is not under ``root``."""
    return [(e.name, f) for e in entries for f in e.files if not os.path.exists(os.path.join(root, f))]
