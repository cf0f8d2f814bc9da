"""Run entries' steps, each command a subprocess ``python -m prgflow ...``, and record them; resumable.

- An entry whose record says it is fresh (same command, same weights, outputs unchanged) is
  skipped, unless ``fresh``; so a run stopped half-way continues with the first entry not finished.
- A record is written only when every step of the entry succeeded and every output exists: an
  interrupted entry is run again from its start.
- Each command runs with the repository as its current folder (the shipped weights are read from
  there); its printed text and errors go to ``WORK/logs/ENTRY.log``.
- Files made of what a command printed replace this machine's scratch path with ``WORK``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from typing import Callable, Sequence

from prgflow import optional
from prgflow.deploy.speed import cpu_flags, machine_name
from prgflow.io_utils import write_text_atomic
from prgflow.results.entry import DISPLAY, Command, Copy, Entry, Layout, PythonCall, Step
from prgflow.results.manifest import load_manifest, make_record, save_record, status, weights_file


@dataclass(frozen=True)
class RunConfig:
    root: str  # the repository: current folder of every command, where the shipped weights are read
    out: str  # where results are written: ``root`` (the committed files) or another folder, same layout
    work: str  # scratch folder; each entry gets WORK/ENTRY, emptied before it runs
    quick: bool = False
    fresh: bool = False  # run entries even when their record says they are current
    keep_going: bool = False  # after a failed entry, run the next ones


@dataclass(frozen=True)
class Outcome:
    entry: str
    state: str  # "done", "skipped" or "failed"
    seconds: float = 0.0
    message: str = ""


class StepFailed(Exception):
    """One step of an entry failed; the message is one line."""


def same_path(a: str, b: str) -> bool:
    return os.path.realpath(a) == os.path.realpath(b)


def layout_for(cfg: RunConfig, work_dir: str) -> Layout:
    """Paths as the commands see them: relative to the repository where they lie in it, absolute elsewhere."""
    def shown(path: str) -> str:
        rel = os.path.relpath(os.path.realpath(path), os.path.realpath(cfg.root))
        return os.path.abspath(path) if rel.startswith("..") else rel

    return Layout(out="" if same_path(cfg.out, cfg.root) else shown(cfg.out), work=shown(work_dir))


def child_env() -> dict[str, str]:
    """The environment of a command: this one, with this prgflow first on the import path."""
    env = dict(os.environ)
    here = os.path.dirname(os.path.dirname(os.path.abspath(optional.__file__)))
    env["PYTHONPATH"] = here + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def preflight(entry: Entry, cfg: RunConfig) -> str:
    """Why ``entry`` cannot run here ('' if it can): a missing optional package or shipped model.

    Every entry counts PyTorch among its packages: the results compare, train or export the PyTorch networks."""
    absent = [m for m in dict.fromkeys(("torch", *entry.extras)) if not optional.available(m)]
    if absent:
        return f"needs the optional package(s) {', '.join(absent)}: {optional.install_hint(optional.extra_of(absent[0]))}"
    gone = [n for n in entry.weights if not os.path.isfile(weights_file(cfg.root, n))]
    if gone:
        return f"needs the shipped weights of {', '.join(gone)} (prgflow/pretrained/NAME/model.safetensors)"
    return ""


def host_mismatch(entry: Entry, flags: set[str]) -> str:
    """Why this host is not the kind ``entry.host`` measures ('' if it is), from the CPU's ``flags``."""
    wrong = [f for f in entry.host if ((f[1:] in flags) if f.startswith("!") else (f not in flags))]
    if not wrong:
        return ""
    wanted = ", ".join(f"without {f[1:]}" if f.startswith("!") else f"with {f}" for f in entry.host)
    return f"its files are the numbers of a CPU {wanted}; this one is not ({machine_name()})"


def _run(argv: list[str], cfg: RunConfig, log) -> subprocess.CompletedProcess:
    done = subprocess.run(argv, cwd=cfg.root, env=child_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True, errors="replace")
    log.write(f"$ {' '.join(argv[2:]) if argv[1] == '-m' else argv[-1]}\n{done.stdout}{done.stderr}exit {done.returncode}\n\n")
    log.flush()
    return done


def _last_line(text: str) -> str:
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return lines[-1][:300] if lines else "no message"


def run_step(step: Step, layout: Layout, cfg: RunConfig, log, captured: dict[str, list[str]], work_dir: str) -> None:
    """Run one step; a command's printed text is kept in ``captured`` when its ``stdout`` names a file."""
    if isinstance(step, Copy):
        src = os.path.join(cfg.root, layout.fill(step.src))
        if not os.path.isfile(src):
            raise StepFailed(f"{step.text(DISPLAY)}: the command before it did not write the source file")
        dst = os.path.join(cfg.out, step.dst)
        os.makedirs(os.path.dirname(dst), exist_ok=True)
        shutil.copyfile(src, dst)
        return
    if isinstance(step, PythonCall):
        done = _run([sys.executable, "-c", step.code(layout)], cfg, log)
    else:
        done = _run([sys.executable, "-m", "prgflow", *(layout.fill(a) for a in step.argv)], cfg, log)
    if done.returncode != 0:
        raise StepFailed(f"`{step.text(DISPLAY)}` exited with {done.returncode}: {_last_line(done.stderr or done.stdout)}")
    if isinstance(step, Command) and step.stdout:
        text = done.stdout.replace(os.path.abspath(work_dir), "WORK").replace(layout.work, "WORK")
        heading = f"## {step.text(DISPLAY)}\n" if step.heading else ""
        captured.setdefault(step.stdout, []).append(heading + text)


def run_entry(entry: Entry, cfg: RunConfig) -> Outcome:
    """Run every step of ``entry`` (its quick variant under ``cfg.quick``) and record it; never raises for a failed step."""
    start = time.monotonic()
    why = preflight(entry, cfg)
    if why:
        return Outcome(entry.name, "failed", 0.0, why)
    work_dir = os.path.join(cfg.work, entry.name)
    shutil.rmtree(work_dir, ignore_errors=True)  # nothing of an earlier run is reused
    os.makedirs(work_dir)
    os.makedirs(os.path.join(cfg.work, "logs"), exist_ok=True)
    log_path = os.path.join(cfg.work, "logs", f"{entry.name}.log")
    layout = layout_for(cfg, work_dir)
    captured: dict[str, list[str]] = {}
    try:
        with open(log_path, "w", encoding="utf-8") as log:
            for step in entry.steps_of(cfg.quick):
                run_step(step, layout, cfg, log, captured, work_dir)
        for path, parts in captured.items():
            headed = any(s.heading for s in entry.steps_of(cfg.quick) if isinstance(s, Command) and s.stdout == path)
            header = (f"# written by prgflow report (entry {entry.name}): what each command printed, "
                      "below the '## prgflow ...' line that ran it\n") if headed else ""
            write_text_atomic(os.path.join(cfg.out, path), header + "".join(parts))
        absent = [p for p in entry.outputs_of(cfg.quick) if not os.path.exists(os.path.join(cfg.out, p))]
        if absent:
            raise StepFailed(f"its steps succeeded but did not write {', '.join(absent)}")
    except StepFailed as err:
        return Outcome(entry.name, "failed", time.monotonic() - start, f"{err} (log: {log_path})")
    seconds = time.monotonic() - start
    save_record(cfg.out, entry.name, make_record(entry, cfg.out, cfg.root, cfg.quick, seconds))
    return Outcome(entry.name, "done", seconds)


def run_entries(entries: Sequence[Entry], cfg: RunConfig, say: Callable[[str], None] = print) -> list[Outcome]:
    """Run the entries in order, skipping those that are current; stop at the first failure unless ``keep_going``."""
    outcomes: list[Outcome] = []
    records = load_manifest(cfg.out)
    for i, entry in enumerate(entries, 1):
        tag = f"[{i}/{len(entries)}] {entry.name}"
        if not cfg.fresh and status(entry, records.get(entry.name), cfg.out, cfg.root, cfg.quick).fresh:
            outcomes.append(Outcome(entry.name, "skipped", 0.0, "up to date"))
            say(f"{tag}: up to date, skipped")
            continue
        other_host = "" if cfg.quick else host_mismatch(entry, cpu_flags())
        if other_host:
            outcomes.append(Outcome(entry.name, "skipped", 0.0, other_host))
            say(f"{tag}: skipped: {other_host}")
            continue
        cost = "" if cfg.quick else f" (about {format_minutes(entry.minutes)})"
        say(f"{tag}: running{cost}")
        outcome = run_entry(entry, cfg)
        outcomes.append(outcome)
        if outcome.state == "done":
            say(f"{tag}: done in {format_seconds(outcome.seconds)}")
        else:
            say(f"{tag}: FAILED: {outcome.message}")
            if not cfg.keep_going:
                break
    return outcomes


def format_minutes(minutes: float) -> str:
    if minutes < 1:
        return "under a minute"
    return f"{minutes:.0f} min" if minutes < 120 else f"{minutes / 60:.1f} h"


def format_seconds(seconds: float) -> str:
    return f"{seconds:.1f} s" if seconds < 120 else f"{seconds / 60:.1f} min"
