"""Train the runs of several tables in parallel worker processes (``prgflow experiments ... --jobs N``).

Each run is trained by :meth:`Runner.ensure_trained` in a fresh (spawned)
process, so every worker has its own torch thread pool of ``budget.threads``;
the run lock (:mod:`prgflow.experiments.run_lock`) keeps two workers off one
folder.  Distilled students wait for their teacher: runs go in waves, a run
whose teacher is not done yet goes in the next wave.  A failed run is reported
and the others go on; the tables are then written from what is done.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

from prgflow.experiments.runner import Budget, Runner
from prgflow.experiments.spec import RunSpec, TableSpec


def runs_of(tables: list[TableSpec]) -> list[RunSpec]:
    """Every run the tables need, each once, teachers before their students."""
    out: list[RunSpec] = []
    for t in tables:
        out.extend(s for s in t.runs() if s not in out)
    return out


def exit_with_parent(parent_pid: int, poll_s: float = 2.0) -> None:
    """Worker initializer: end this worker when the process that started it is gone.

    A killed ``prgflow experiments`` (``kill PID``, a lost SSH session) would
    otherwise leave its workers training; they are re-parented, so a changed
    ``os.getppid()`` means the parent died.  Checkpoints are written
    atomically and a dead trainer's run lock is taken over, so the rerun
    resumes where they stopped.
    """

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _train_one(spec: RunSpec, budget: Budget, runs_dir: str) -> str:
    return Runner(budget, runs_dir).ensure_trained(spec)


def _waves(specs: list[RunSpec]) -> list[list[RunSpec]]:
    """Split into waves: a distilled student goes one wave after its teacher."""
    depth: dict[RunSpec, int] = {}

    def level(s: RunSpec) -> int:
        if s not in depth:
            depth[s] = level(s.teacher) + 1 if (s.method == "distill" and s.teacher is not None) else 0
        return depth[s]

    waves: list[list[RunSpec]] = []
    for s in specs:
        k = level(s)
        while len(waves) <= k:
            waves.append([])
        waves[k].append(s)
    return waves


def train_parallel(specs: list[RunSpec], budget: Budget, runs_dir: str, jobs: int, progress: bool = True) -> dict[RunSpec, str]:
    """Train ``specs`` on ``jobs`` processes; return ``{spec: error message}`` of the runs that failed."""
    from tqdm import tqdm

    runner = Runner(budget, runs_dir, train=False)
    todo = [s for s in specs if not os.path.isfile(os.path.join(runner.run_dir(s), "done.json"))]
    failed: dict[RunSpec, str] = {}
    bar = tqdm(total=len(todo), desc=f"training runs ({jobs} jobs)", unit="run", disable=not progress)
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=exit_with_parent, initargs=(os.getpid(),)) as pool:
        for wave in _waves(todo):
            wave = [s for s in wave if s.teacher is None or s.method != "distill" or s.teacher not in failed]
            futures = {pool.submit(_train_one, s, budget, runs_dir): s for s in wave}
            for fut in as_completed(futures):
                spec = futures[fut]
                try:
                    fut.result()
                except Exception as e:  # noqa: BLE001 - reported per run, the others go on
                    failed[spec] = f"{type(e).__name__}: {e}"
                    bar.write(f"run failed: {spec.describe()}: {failed[spec]}")
                bar.update(1)
    bar.close()
    return failed
