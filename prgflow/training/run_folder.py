"""What a run folder holds, and the checks made before a trainer touches one.

A run folder (``TrainConfig.out_dir``) holds ``config.json``, ``train_log.csv``,
the checkpoints ``ckpt-N.*`` with ``last.json`` naming the newest,
``best.safetensors``, TensorBoard's ``tb/``, a recipe's later stages
``stage-K/`` and, while a trainer uses it, ``train.lock``.

- A fresh run needs a folder that is new or empty: one that holds a run is
  refused (``--resume`` continues it, ``--overwrite`` deletes it first), and so
  is one that holds anything else (never train into a folder of other files).
- ``--overwrite`` deletes the run's own files only (the names above), never
  files it does not know.
- ``--resume`` needs a folder that holds a run (a mistyped or empty folder is
  refused, not silently started afresh).
"""

from __future__ import annotations

import logging
import os
import re
import shutil

from prgflow.errors import InputError, PRGFlowError
from prgflow.training.run_lock import LOCK_NAME

log = logging.getLogger(__name__)

RUN_FILES = ("config.json", "last.json", "train_log.csv", "best.safetensors")
RUN_FOLDERS = ("tb",)
# ckpt-N.safetensors / .optim.pt / .ema.safetensors / .json, a recipe's stage-K, an interrupted atomic write
_RUN_PATTERN = re.compile(r"^(ckpt-\d+\.(safetensors|optim\.pt|ema\.safetensors|json)|stage-\d+|\.tmp-.*)$")


def is_run_entry(name: str) -> bool:
    """Whether ``name`` (an entry of a run folder) is one a trainer writes."""
    return name in RUN_FILES or name in RUN_FOLDERS or bool(_RUN_PATTERN.match(name))


def folder_entries(out_dir: str) -> tuple[list[str], list[str]]:
    """``(run entries, other entries)`` of ``out_dir``, sorted; the lock file is neither."""
    names = sorted(n for n in os.listdir(out_dir) if n != LOCK_NAME)
    return [n for n in names if is_run_entry(n)], [n for n in names if not is_run_entry(n)]


def holds_run(out_dir: str) -> bool:
    """Whether ``out_dir`` is a folder holding a training run's files."""
    return os.path.isdir(out_dir) and bool(folder_entries(out_dir)[0])


def _listing(names: list[str], limit: int = 4) -> str:
    shown = ", ".join(names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


def _describe(out_dir: str, run: list[str]) -> str:
    """``last checkpoint at step 600, 9 files`` (or the files, when the checkpoint record cannot be read)."""
    from prgflow.training.checkpoint import read_json_mapping

    try:
        step = read_json_mapping(os.path.join(out_dir, "last.json"), "checkpoint record").get("step")
    except PRGFlowError:
        step = None
    if isinstance(step, int):
        return f"last checkpoint at step {step}, {len(run)} files"
    return _listing(run)


def _check_folder_path(out_dir: str) -> None:
    from prgflow.io_utils import ensure_writable_dir

    if not out_dir:
        raise InputError("out_dir is empty; give the run folder (--out-dir DIR)")
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise InputError(f"out_dir {out_dir} is a file, not a folder; give a run folder (--out-dir DIR)")
    ensure_writable_dir(out_dir, "out_dir")


def check_fresh_folder(out_dir: str, overwrite: bool = False) -> list[str]:
    """Refuse to start a new run in ``out_dir`` unless it is new or empty; returns what ``--overwrite`` will delete.

    Reads only: nothing is deleted here (:func:`clear_run` does it, under the run lock).
    """
    _check_folder_path(out_dir)
    if not os.path.exists(out_dir):
        return []
    run, other = folder_entries(out_dir)
    if run and not overwrite:
        raise InputError(f"out_dir {out_dir} already holds a training run ({_describe(out_dir, run)}); continue it with "
                         "--resume, delete it and start over with --overwrite, or choose another --out-dir")
    if other and not run and not overwrite:
        raise InputError(f"out_dir {out_dir} is not empty ({_listing(other)}) and holds no training run; "
                         "choose a new or empty folder with --out-dir")
    return run


def check_resumable_folder(out_dir: str) -> None:
    """Refuse ``--resume`` on a folder that holds no run (missing, empty, mistyped, a folder of other files)."""
    if not os.path.isdir(out_dir):
        raise InputError(f"--resume: out_dir {out_dir} does not exist; check the path, or drop --resume to start a new run")
    _check_folder_path(out_dir)
    run, other = folder_entries(out_dir)
    if not run:
        what = f"it holds only {_listing(other)}" if other else "it is empty"
        raise InputError(f"--resume: out_dir {out_dir} holds no training run ({what}); check the path, "
                         "or drop --resume to start a new run")


def clear_run(out_dir: str) -> list[str]:
    """Delete the run files of ``out_dir`` (and of its ``stage-K`` folders); other files stay. Returns what went."""
    if not os.path.isdir(out_dir):
        return []
    gone = []
    for name in folder_entries(out_dir)[0]:
        path = os.path.join(out_dir, name)
        if name.startswith("stage-") and os.path.isdir(path):
            gone += [os.path.join(name, g) for g in clear_run(path)]
            if not os.listdir(path):
                os.rmdir(path)
        elif os.path.isdir(path) and not os.path.islink(path):
            shutil.rmtree(path)
        else:
            os.unlink(path)
        gone.append(name)
    return gone


__all__ = ["check_fresh_folder", "check_resumable_folder", "clear_run", "folder_entries", "holds_run", "is_run_entry"]
