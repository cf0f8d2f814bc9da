"""One trainer per run folder: a lock file holding the owner's process id.

``prgflow train`` and ``prgflow experiments`` (or the workers of ``--jobs N``)
may ask for the same run folder: the first takes ``<run>/train.lock``; the
second gets a clear error instead of two processes writing one checkpoint.  A
lock whose process is gone (a killed job) is taken over, so a resumed command
never has to clean up by hand.  Within one process the lock is re-entrant: the
experiments runner holds it around :func:`prgflow.training.train`, which takes
it again.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from typing import Iterator

from prgflow.errors import ConfigError

LOCK_NAME = "train.lock"

# lock file (real path) -> how many nested holders in this process
_HELD: dict[str, int] = {}


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def _holder(path: str) -> int | None:
    try:
        with open(path, encoding="utf-8") as f:
            return int(f.read().strip() or "0") or None
    except (FileNotFoundError, ValueError):
        return None


def lock_holder(run_dir: str) -> int | None:
    """The process id of a live trainer holding ``run_dir``'s lock, else None (no lock, or a stale one)."""
    pid = _holder(os.path.join(run_dir, LOCK_NAME))
    return pid if pid is not None and _alive(pid) else None


def _acquire(run_dir: str, path: str) -> None:
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
        except FileExistsError:
            pid = _holder(path)
            if pid is not None and pid != os.getpid() and _alive(pid):
                raise ConfigError(f"run {run_dir} is being trained by process {pid}; wait for it to finish "
                                  f"(or remove {path} if that process is not a trainer)") from None
            try:
                os.unlink(path)  # stale: its owner is gone (or an earlier process had our id)
            except FileNotFoundError:
                pass
            continue
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(str(os.getpid()))
        return
    # another process took the stale lock between our two tries
    raise ConfigError(f"run {run_dir} was just locked by another process; rerun the command once it has finished")


@contextmanager
def run_lock(run_dir: str) -> Iterator[None]:
    """Hold ``run_dir/train.lock`` while the body runs; raise :class:`ConfigError` if a live process holds it."""
    path = os.path.join(run_dir, LOCK_NAME)
    os.makedirs(run_dir, exist_ok=True)
    key = os.path.realpath(path)
    if _HELD.get(key):  # this process holds it already (an outer caller)
        _HELD[key] += 1
        try:
            yield
        finally:
            _HELD[key] -= 1
        return
    _acquire(run_dir, path)
    _HELD[key] = 1
    try:
        yield
    finally:
        del _HELD[key]
        if _holder(path) == os.getpid():
            os.unlink(path)
