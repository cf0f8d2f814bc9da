"""A run's lineage: the warm starts behind it, their step counts and their training logs.

A run folder (``prgflow train``'s ``out_dir``) holds ``config.json`` (whose ``init_from``
names the weights it started from), ``last.json`` (its last step) and ``train_log.csv``.
Following ``init_from`` back through run folders gives the stages of a recipe
(``prgflow.training.recipe``) in order; a shipped model's folder ends the walk with the
step count it records (``trained_steps`` + ``warm_start_steps``).
"""

from __future__ import annotations

import csv
import json
import os


def _read_json(path: str) -> dict | None:
    """A JSON object, or None (missing, unreadable, or not an object)."""
    try:
        with open(path, encoding="utf-8") as f:
            obj = json.load(f)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return obj if isinstance(obj, dict) else None


def _trained_steps(folder: str, cfg: dict) -> int:
    trained = cfg.get("trained_steps")
    if trained is None:
        trained = (_read_json(os.path.join(folder, "last.json")) or {}).get("step", 0)
    return trained if isinstance(trained, int) and not isinstance(trained, bool) else 0


def warm_start_steps(init_from: str, _seen: frozenset[str] = frozenset()) -> int:
    """Steps behind a warm start: those of the run whose weights ``init_from`` names, and of the runs
    behind that one (0 for none or unknown).  The run is a shipped model's folder (its config has
    ``trained_steps``) or a run folder (a recipe's previous stage: its ``last.json`` step)."""
    if not init_from:
        return 0
    folder = os.path.dirname(os.path.abspath(init_from))
    prev = _read_json(os.path.join(folder, "config.json"))
    if prev is None or folder in _seen:
        return 0
    behind = prev.get("warm_start_steps")
    if behind is None:
        behind = warm_start_steps(prev.get("init_from", ""), _seen | {folder})
    return _trained_steps(folder, prev) + int(behind)


def _step(row: dict) -> int | None:
    try:
        return int(float(row.get("step") or ""))
    except (TypeError, ValueError, OverflowError):
        return None


def read_log(path: str) -> list[dict]:
    """A run's ``train_log.csv`` rows; a run restarted from scratch in the same folder appends from
    step 0 again, and only its last pass is kept.  A row without a readable step (one a crash cut
    short) is left out."""
    with open(path, newline="", encoding="utf-8", errors="replace") as f:
        rows = [r for r in csv.DictReader(f) if _step(r) is not None]
    for r in rows:
        r.setdefault("loss", "")
        r["loss"] = r["loss"] or ""
    restart = max((i for i in range(1, len(rows)) if rows[i]["loss"]
                   and int(float(rows[i]["step"])) < int(float(rows[i - 1]["step"]))), default=0)
    return rows[restart:]


def stage_folders(run_dir: str) -> list[str]:
    """The run folders behind ``run_dir`` that have a training log, earliest first, ``run_dir`` last."""
    folders, seen = [], set()
    folder = os.path.abspath(run_dir)
    while folder not in seen and os.path.isfile(os.path.join(folder, "train_log.csv")):
        seen.add(folder)
        folders.append(folder)
        init_from = (_read_json(os.path.join(folder, "config.json")) or {}).get("init_from", "")
        if not init_from:
            break
        folder = os.path.dirname(os.path.abspath(init_from))
    return folders[::-1]


def chained_log(run_dir: str, before: list[dict] | None = None) -> list[dict]:
    """The training logs of ``run_dir`` and the stages behind it, on one step axis.

    Each row gets ``stage`` (1 for the earliest) and ``step`` counted from the first step behind it: a
    warm start whose log is not in a run folder (a shipped model) shifts the axis by its steps, and
    ``before`` (that model's published chained log, when there is one) comes first with its own stages.
    """
    folders = stage_folders(run_dir)
    out = [dict(r) for r in before or []]
    if not folders:
        return out
    first_cfg = _read_json(os.path.join(folders[0], "config.json")) or {}
    offset = warm_start_steps(first_cfg.get("init_from", ""))
    first_stage = max((int(r["stage"]) for r in out if r.get("stage")), default=0) + 1 if out else 1
    for k, folder in enumerate(folders, start=first_stage):
        rows = read_log(os.path.join(folder, "train_log.csv"))
        for r in rows:
            out.append({**r, "step": int(float(r["step"])) + offset, "stage": k})
        cfg = _read_json(os.path.join(folder, "config.json")) or {}
        offset += _trained_steps(folder, cfg) or max((int(float(r["step"])) for r in rows), default=0)
    return out


def write_log(rows: list[dict], path: str, fields: tuple[str, ...]) -> None:
    """Write chained rows as CSV (``step``, ``stage``, then ``fields``), atomically."""
    from prgflow.io_utils import atomic_path

    cols = ["step", "stage"] + [f for f in fields if f not in ("step", "stage")]
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
            w.writeheader()
            for r in rows:
                w.writerow({c: r.get(c, "") for c in cols})


__all__ = ["chained_log", "read_log", "stage_folders", "warm_start_steps", "write_log"]
