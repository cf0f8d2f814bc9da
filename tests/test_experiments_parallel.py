"""Parallel training of experiment runs: the run lock, the teacher-first waves, the schedule in the run hash."""

from __future__ import annotations

import os
import subprocess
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
