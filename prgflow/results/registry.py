"""Every result entry, by name: the catalogue modules register them, ``prgflow report`` and the tests read them.

Run order is registration order, training entries first (they write the shipped weights the
benchmarks read).  A new committed result file needs an entry in a catalogue module; until it has
one, ``prgflow report --check`` (and ``tests/test_report.py``) name it as uncovered.
"""

from __future__ import annotations

import fnmatch
import importlib
from typing import Iterable, Sequence

from prgflow.errors import RegistryError
from prgflow.results.entry import KINDS, Entry

CATALOGUES = (
    "prgflow.results.catalogue_training",
    "prgflow.results.catalogue_studies",
    "prgflow.results.catalogue_benchmarks",
    "prgflow.results.catalogue_deploy",
    "prgflow.results.catalogue_flights",
)

# files of docs/results that are not results: the folder's own page and the report's manifest
NOT_RESULTS = ("docs/results/README.md", "docs/results/.report.json")

_ENTRIES: dict[str, Entry] = {}
_loaded = False


def register(*entries: Entry) -> None:
    """Add entries; a name or an output claimed twice is a bug in a catalogue."""
    owner = {path: e.name for e in _ENTRIES.values() for path in e.files}
    for entry in entries:
        if entry.name in _ENTRIES:
            raise RegistryError(f"result entry {entry.name!r} is registered twice")
        for path in entry.files:
            if path in owner:
                raise RegistryError(f"{path} is claimed by entries {owner[path]!r} and {entry.name!r}")
            owner[path] = entry.name
        _ENTRIES[entry.name] = entry


def _load() -> None:
    global _loaded
    if not _loaded:
        _loaded = True
        for module in CATALOGUES:
            importlib.import_module(module)


def all_entries() -> list[Entry]:
    """Every entry in run order: training, then benchmarks."""
    _load()
    order = list(KINDS)
    return sorted(_ENTRIES.values(), key=lambda e: order.index(e.kind))  # stable: registration order within a kind


def get_entry(name: str) -> Entry:
    _load()
    try:
        return _ENTRIES[name]
    except KeyError:
        raise RegistryError(f"unknown result entry {name!r}; `prgflow report --list` names them") from None


def owner_of(path: str, entries: Iterable[Entry] | None = None) -> Entry | None:
    """The entry that accounts for a repository-relative file, if any."""
    for entry in all_entries() if entries is None else entries:
        if path in entry.files:
            return entry
    return None


def select(patterns: Sequence[str], entries: Sequence[Entry] | None = None) -> list[Entry]:
    """Entries whose name, or one of whose files, matches a pattern (shell wildcards); all of them for no pattern.

    A pattern that matches nothing is an error naming the entries, so a typo never selects nothing quietly.
    """
    pool = list(all_entries() if entries is None else entries)
    if not patterns:
        return pool
    chosen: list[Entry] = []
    for pattern in patterns:
        hits = [e for e in pool if fnmatch.fnmatch(e.name, pattern) or any(fnmatch.fnmatch(f, pattern) for f in e.files)]
        if not hits:
            names = ", ".join(e.name for e in pool)
            raise RegistryError(f"--only {pattern!r} matches no entry (nor any of their files); entries: {names}")
        chosen += [e for e in hits if e not in chosen]
    return [e for e in pool if e in chosen]  # run order, not pattern order
