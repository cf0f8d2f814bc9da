"""Parallel training of experiment runs: the run lock, the teacher-first waves, the schedule in the run hash."""

from __future__ import annotations

import os
import subprocess
import time
import sys

import pytest

from prgflow.errors import ConfigError
from prgflow.experiments.parallel import _waves, runs_of, train_parallel
from prgflow.experiments.run_lock import LOCK_NAME, run_lock
from prgflow.experiments.runner import Budget, Runner
from prgflow.experiments.spec import Row, RunSpec, TableSpec, ERROR_COLUMNS

TEACHER = RunSpec("vanilla", "large", "PSx1")
STUDENT = RunSpec("vanilla", "small", "PSx1")
DISTILLED = RunSpec("vanilla", "small", "PSx1", method="distill", teacher=TEACHER)
TINY = Budget(steps=2, batch_size=2, eval_pairs=4, source="procedural")


def test_lock_refuses_a_live_holder_and_takes_over_a_dead_one(tmp_path):
    run = str(tmp_path / "run")
    os.makedirs(run)
    lock = os.path.join(run, LOCK_NAME)
    with open(lock, "w") as f:
        f.write(str(os.getppid()))  # our parent: alive
    with pytest.raises(ConfigError, match=f"being trained by process {os.getppid()}"):
        with run_lock(run):
            pass
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    with open(lock, "w") as f:
        f.write(str(dead.pid))
    with run_lock(run):
        with open(lock) as f:
            assert int(f.read()) == os.getpid()
    assert not os.path.exists(lock)  # released


def test_waves_put_distilled_students_after_their_teacher():
    waves = _waves([DISTILLED, STUDENT, TEACHER])
    assert waves == [[STUDENT, TEACHER], [DISTILLED]]
    table = TableSpec("T", "t", "c", ERROR_COLUMNS, (Row("d", DISTILLED), Row("s", STUDENT), Row("t", TEACHER)))
    assert runs_of([table, table]) == [TEACHER, DISTILLED, STUDENT]  # teacher first, each once


def test_schedule_is_part_of_the_run_hash():
    assert STUDENT.key(Budget(schedule="cosine").training()) != STUDENT.key(Budget(schedule="constant").training())
    assert Budget(steps=1000).warmup_steps == 100 and Budget(steps=10_000).warmup_steps == 300


def test_parallel_training_finishes_every_run_once(tmp_path):
    failed = train_parallel([STUDENT, DISTILLED], TINY, str(tmp_path), jobs=2, progress=False)
    assert failed == {}
    runner = Runner(TINY, str(tmp_path), train=False)
    for spec in (STUDENT, TEACHER, DISTILLED):  # the teacher was trained for the distilled student
        assert os.path.isfile(os.path.join(runner.run_dir(spec), "done.json"))
        assert not os.path.exists(os.path.join(runner.run_dir(spec), LOCK_NAME))


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # an exited process that nobody has reaped yet (a zombie) has ended too
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return True


def test_workers_end_when_their_parent_is_killed(tmp_path):
    script = (
        "import os, multiprocessing, time\n"
        "from concurrent.futures import ProcessPoolExecutor\n"
        "from prgflow.experiments.parallel import exit_with_parent\n"
        "if __name__ == '__main__':\n"
        "    pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context('spawn'),\n"
        "                               initializer=exit_with_parent, initargs=(os.getpid(), 0.2))\n"
        "    print(pool.submit(os.getpid).result(), flush=True)\n"
        "    pool.submit(time.sleep, 120)\n"
        "    time.sleep(0.5)\n"
        "    os._exit(0)  # the parent dies without shutting the pool down\n"
    )
    path = tmp_path / "parent.py"
    path.write_text(script)
    out = subprocess.run([sys.executable, str(path)], capture_output=True, text=True, timeout=120)
    worker = int(out.stdout.split()[0])
    deadline = time.time() + 30
    while time.time() < deadline:
        if not _running(worker):
            return  # the orphaned worker ended by itself
        time.sleep(0.2)
    os.kill(worker, 9)
    pytest.fail("the orphaned worker kept running after its parent died")
