"""Publish a finished run as a shipped model.

Writes ``prgflow/pretrained/<name>/`` (model.safetensors, config.json,
eval.json) and ``docs/models/<name>/`` (the same config and eval, the training
CSV of the run and of the recipe stages behind it, and a PNG of the curve).  The evaluation is on the frozen test
sets of the embedded corpus and, for generalisation, on the same protocol cut
from procedural images the model never saw (validation seeds are disjoint
from training seeds, and these use a third seed range).
"""

from __future__ import annotations

import json
import os
import shutil

from prgflow.data.frozen import SET_NAMES, frozen_set
from prgflow.errors import CheckpointError
from prgflow.evaluation.deep import evaluate_model
from prgflow.io_utils import write_json_atomic
from prgflow.training.lineage import chained_log, read_log, stage_folders, warm_start_steps, write_log
from prgflow.training.loop import CSV_FIELDS

GENERALISATION_SOURCE = "procedural-val"


def plot_training_curve(csv_path: str, png_path: str, title: str) -> None:
    """Loss and validation error against step; a chained log (with ``stage``) marks where each stage starts."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps, losses, vsteps, ves, vet, starts = [], [], [], [], [], []
    rows = read_log(csv_path)
    stage = None
    for row in rows:
        step = int(float(row["step"]))
        if row.get("stage") and row["stage"] != stage:
            if stage is not None:
                starts.append(step)
            stage = row["stage"]
        if row["loss"]:
            steps.append(step)
            losses.append(float(row["loss"]))
        if row["val_e_scale"]:
            vsteps.append(step)
            ves.append(float(row["val_e_scale"]))
            vet.append(float(row["val_e_trans"]))
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    a.plot(steps, losses, lw=0.8)
    a.set_yscale("log")
    a.set_xlabel("step (batch 32)")
    a.set_ylabel("training loss (L2 on h, all blocks)")
    b.plot(vsteps, ves, "o-", ms=3, label="E_scale")
    b.plot(vsteps, vet, "s-", ms=3, label="E_trans")
    b.set_xlabel("step")
    b.set_ylabel("validation median error (paper px)")
    for ax in (a, b):
        for x in starts:
            ax.axvline(x, color="grey", ls=":", lw=0.8)
    b.legend(title="dotted: a stage starts" if starts else None)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)


def _published_log_behind(run_dir: str, package_root: str, docs_root: str) -> list[dict] | None:
    """The published (chained) log of the shipped model the lineage of ``run_dir`` starts from, if any."""
    folders = stage_folders(run_dir)
    if not folders:
        return None
    with open(os.path.join(folders[0], "config.json"), encoding="utf-8") as f:
        init_from = json.load(f).get("init_from", "")
    if not init_from:
        return None
    shipped = os.path.dirname(os.path.abspath(init_from))
    if os.path.dirname(shipped) != os.path.abspath(package_root):
        return None
    log = os.path.join(docs_root, os.path.basename(shipped), "train_log.csv")
    return read_log(log) if os.path.isfile(log) else None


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
    # the whole lineage's log on one step axis: every recipe stage behind this run and, for a
    # continuation of a shipped model, that model's published log first (read before NAME is overwritten)
    lineage_log = chained_log(run_dir, _published_log_behind(run_dir, package_root, docs_root))
    pkg = os.path.join(package_root, name)
    doc = os.path.join(docs_root, name)
    for d in (pkg, doc):
        os.makedirs(d, exist_ok=True)
        write_json_atomic(os.path.join(d, "config.json"), cfg)
        write_json_atomic(os.path.join(d, "eval.json"), rows)
    shutil.copyfile(weights, os.path.join(pkg, "model.safetensors"))
    write_log(lineage_log, os.path.join(doc, "train_log.csv"), CSV_FIELDS)
    plot_training_curve(os.path.join(doc, "train_log.csv"), os.path.join(doc, "training_curve.png"), name)
    return rows
