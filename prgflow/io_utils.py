"""Atomic writes, strict JSON and output paths checked before the work.

A file written here is either its old or its new version, never half: the data
goes to a temporary file beside the target, is flushed to disk (``fsync``), and
is renamed over the target; the folder is synced after the rename.  New files
get the mode the user's umask gives (``0o666 & ~umask``), not ``mkstemp``'s 0600.

JSON is strict: NaN and infinities (which JSON has no word for) are written as
``null``, so every file and every ``--json`` line parses with any JSON reader.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from contextlib import contextmanager
from typing import Any, Iterator

from prgflow.errors import CheckpointError, InputError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync_path(path: str) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    except OSError:  # some file systems cannot sync a folder
        pass
    finally:
        os.close(fd)


@contextmanager
def atomic_path(path: str) -> Iterator[str]:
    """Yield a temporary path beside ``path``; sync it and rename it over ``path`` on success."""
    directory = os.path.dirname(os.path.abspath(path)) or "."
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=os.path.splitext(path)[1], dir=directory)
    os.close(fd)
    try:
        yield tmp
        if os.path.exists(tmp):
            os.chmod(tmp, 0o666 & ~_umask())
            _fsync_path(tmp)
        os.replace(tmp, path)
        _fsync_path(directory)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_text_atomic(path: str, text: str) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)


def write_json_atomic(path: str, obj: Any) -> None:
    write_text_atomic(path, dumps_strict(obj, indent=2) + "\n")


def strict_json_value(obj: Any) -> Any:
    """``obj`` with numpy scalars / arrays made plain and every NaN or infinity replaced by ``None``."""
    import numpy as np

    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: strict_json_value(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict_json_value(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return strict_json_value(obj.tolist())
    if isinstance(obj, np.generic):
        return strict_json_value(obj.item())
    return obj


def dumps_strict(obj: Any, **kwargs: Any) -> str:
    """``json.dumps`` that never writes NaN / Infinity (they become ``null``)."""
    return json.dumps(strict_json_value(obj), allow_nan=False, default=_json_default, **kwargs)


def _json_default(o: Any) -> Any:
    raise TypeError(f"cannot serialise {type(o).__name__}")


def ensure_writable_file(path: str | os.PathLike, option: str) -> None:
    """Raise :class:`InputError` now, before any work, if ``path`` could not be written later.

    ``option`` names the flag or argument the path came from (``--json``), so the
    message says which input is wrong.  ``-`` (standard output) is always fine.
    Missing parent folders are fine when they can be created.
    """
    path = os.fspath(path)
    if path == "-":
        return
    if not path:
        raise InputError(f"{option}: empty path; give a file name")
    if os.path.isdir(path):
        raise InputError(f"{option} {path}: is a folder; give a file name")
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise InputError(f"{option} {path}: file is not writable; choose another path")
    parent = os.path.dirname(os.path.abspath(path))
    _ensure_creatable_dir(parent, option, path)


def ensure_writable_dir(path: str | os.PathLike, option: str) -> None:
    """Raise :class:`InputError` now if folder ``path`` could not be created or written into."""
    path = os.fspath(path)
    if not path:
        raise InputError(f"{option}: empty path; give a folder")
    if os.path.exists(path) and not os.path.isdir(path):
        raise InputError(f"{option} {path}: is a file, not a folder; give a folder")
    _ensure_creatable_dir(os.path.abspath(path), option, path)


def _ensure_creatable_dir(directory: str, option: str, given: str) -> None:
    probe = directory
    while not os.path.exists(probe):
        parent = os.path.dirname(probe)
        if parent == probe:
            break
        probe = parent
    if not os.path.isdir(probe):
        raise InputError(f"{option} {given}: {probe} is a file, so the folder cannot be made; choose another path")
    if not os.access(probe, os.W_OK | os.X_OK) or not _can_create_in(probe):
        raise InputError(f"{option} {given}: folder {probe} is not writable; choose a writable path")


def _can_create_in(directory: str) -> bool:
    """Create and remove a probe file in ``directory`` (``os.access`` says yes to root everywhere)."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".prgflow-probe-", dir=directory)
    except OSError:
        return False
    os.close(fd)
    try:
        os.unlink(probe)
    except OSError:
        pass
    return True


def sha256_file(path: str) -> str:
    """The SHA-256 of a file's bytes, hex, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_json_mapping(path: str, what: str, required: tuple[str, ...] = ()) -> dict:
    """A JSON file that must hold an object with the ``required`` keys; :class:`CheckpointError` naming ``path``."""
    try:
        with open(path, encoding="utf-8") as f:
            obj = json.load(f)
    except FileNotFoundError:
        raise CheckpointError(f"{what} not found: {path}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CheckpointError(f"{what} {path} is unreadable or corrupt ({err}); restore it or re-train") from None
    if not isinstance(obj, dict):
        raise CheckpointError(f"{what} {path} holds a JSON {type(obj).__name__}, not an object; restore it or re-train")
    missing = [k for k in required if k not in obj]
    if missing:
        raise CheckpointError(f"{what} {path} lacks {', '.join(repr(k) for k in missing)}; restore it or re-train")
    return obj
