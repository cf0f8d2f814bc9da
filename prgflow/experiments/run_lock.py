"""The run lock of a training folder; it lives in :mod:`prgflow.training.run_lock` (training uses it too)."""

from prgflow.training.run_lock import LOCK_NAME, lock_holder, run_lock

__all__ = ["LOCK_NAME", "lock_holder", "run_lock"]
