"""Publish a finished run as a shipped model.

Writes ``prgflow/pretrained/<name>/`` (model.safetensors, config.json,
eval.json) and ``docs/models/<name>/`` (the same config and eval, the training
CSV and a PNG of the training curve).  The evaluation is on the frozen test
sets of the embedded corpus and, for generalisation, on the same protocol cut
from procedural images the model never saw (validation seeds are disjoint
from training seeds, and these use a third seed range).
"""

from __future__ import annotations

import csv
import json
import os
import shutil

from prgflow.data.frozen import SET_NAMES, frozen_set
from prgflow.errors import CheckpointError
from prgflow.evaluation.deep import evaluate_model
from prgflow.io_utils import write_json_atomic

GENERALISATION_SOURCE = "procedural-val"


def plot_training_curve(csv_path: str, png_path: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps, losses, vsteps, ves, vet = [], [], [], [], []
    with open(csv_path, encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    # a run restarted from scratch appends from step 0 again: keep the last pass only
    restart = max((i for i in range(1, len(rows)) if rows[i]["loss"] and rows[i - 1]["step"]
                   and int(rows[i]["step"]) < int(rows[i - 1]["step"])), default=0)
    for row in rows[restart:]:
        if row["loss"]:
            steps.append(int(row["step"]))
            losses.append(float(row["loss"]))
        if row["val_e_scale"]:
            vsteps.append(int(row["step"]))
            ves.append(float(row["val_e_scale"]))
            vet.append(float(row["val_e_trans"]))
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    a.plot(steps, losses, lw=0.8)
    a.set_yscale("log")
    a.set_xlabel("step (batch 32)")
    a.set_ylabel("training loss (L2 on h, all blocks)")
    b.plot(vsteps, ves, "o-", label="E_scale")
    b.plot(vsteps, vet, "s-", label="E_trans")
    b.set_xlabel("step")
    b.set_ylabel("validation median error (paper px)")
    b.legend()
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)


def _read_json(path: str) -> dict | None:
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except (OSError, json.JSONDecodeError):
        return None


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
    trained = prev.get("trained_steps")
    if trained is None:
        trained = (_read_json(os.path.join(folder, "last.json")) or {}).get("step", 0)
    behind = prev.get("warm_start_steps")
    if behind is None:
        behind = warm_start_steps(prev.get("init_from", ""), _seen | {folder})
    return int(trained) + int(behind)


def publish(run_dir: str, name: str, package_root: str, docs_root: str, n: int = 1000) -> list[dict]:
    from prgflow.estimator import Estimator

    weights = os.path.join(run_dir, "best.safetensors")
    if not os.path.isfile(weights):
        raise CheckpointError(f"{run_dir} has no best.safetensors; train first")
    est = Estimator.from_pretrained(run_dir)
    sets = [frozen_set(s, n) for s in SET_NAMES]
    rows = evaluate_model(est.model, sets, est.grey, name=name)
    gen = [frozen_set(s, n, source=GENERALISATION_SOURCE, seed=4242) for s in ("gamma1-clean", "gamma2-clean")]
    rows += evaluate_model(est.model, gen, est.grey, name=name)
    with open(os.path.join(run_dir, "config.json"), encoding="utf-8") as f:
        cfg = json.load(f)
    with open(os.path.join(run_dir, "last.json"), encoding="utf-8") as f:
        last = json.load(f)
    cfg["trained_steps"] = last["step"]
    cfg["best_step"] = last.get("best_step")
    cfg["warm_start_steps"] = warm_start_steps(cfg.get("init_from", ""))
    pkg = os.path.join(package_root, name)
    doc = os.path.join(docs_root, name)
    for d in (pkg, doc):
        os.makedirs(d, exist_ok=True)
        write_json_atomic(os.path.join(d, "config.json"), cfg)
        write_json_atomic(os.path.join(d, "eval.json"), rows)
    shutil.copyfile(weights, os.path.join(pkg, "model.safetensors"))
    shutil.copyfile(os.path.join(run_dir, "train_log.csv"), os.path.join(doc, "train_log.csv"))
    plot_training_curve(os.path.join(run_dir, "train_log.csv"), os.path.join(doc, "training_curve.png"), name)
    return rows
