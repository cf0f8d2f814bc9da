"""Publish a finished run as a shipped model.

Writes ``prgflow/pretrained/<name>/`` (model.safetensors, config.json,
eval.json) and ``docs/models/<name>/`` (the same config and eval, the training
CSV of the run and of the recipe stages behind it, and a PNG of the curve).  The evaluation is on the frozen test
sets of the embedded corpus and, for generalisation, on the same protocol cut
from procedural images the model never saw (validation seeds are disjoint
from training seeds, and these use a third seed range).
"""

from __future__ import annotations

import logging
import os
import re
import shutil

from prgflow import optional
from prgflow.data.frozen import SET_NAMES, frozen_set
from prgflow.errors import CheckpointError, InputError, PRGFlowError
from prgflow.estimators.network import module_network
from prgflow.evaluation.evaluate import evaluate
from prgflow.io_utils import atomic_path, ensure_writable_dir, write_json_atomic
from prgflow.optional import pyplot
from prgflow.training.checkpoint import load_weights, read_json_mapping, read_model_config
from prgflow.training.lineage import chained_log, read_log, stage_folders, warm_start_steps, write_log
from prgflow.training.loop import CSV_FIELDS

GENERALISATION_SOURCE = "procedural-val"
MODEL_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")

log = logging.getLogger(__name__)


def plot_training_curve(csv_path: str, png_path: str, title: str) -> None:
    """Loss and validation error against step; a chained log (with ``stage``) marks where each stage starts."""
    plt = pyplot("the training-curve plot")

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
    init_from = read_json_mapping(os.path.join(folders[0], "config.json"), "run config").get("init_from", "")
    if not init_from or not isinstance(init_from, str):
        return None
    shipped = os.path.dirname(os.path.abspath(init_from))
    if os.path.dirname(shipped) != os.path.abspath(package_root):
        return None
    log_path = os.path.join(docs_root, os.path.basename(shipped), "train_log.csv")
    return read_log(log_path) if os.path.isfile(log_path) else None


def check_model_name(name: str) -> str:
    """A shipped model's name: one folder name (letters, digits, ``.``, ``_``, ``-``), e.g. ``resnet4-t2s2-large``."""
    if not MODEL_NAME.match(name or "") or name in (".", ".."):
        raise InputError(f"model name {name!r} is not a plain name; use letters, digits, '.', '_' and '-', "
                         "e.g. resnet4-t2s2-large")
    return name


def _read_run(run_dir: str) -> tuple[str, dict, dict]:
    """``(best weights, config.json, last.json)`` of a finished run; :class:`CheckpointError` naming what is wrong."""
    if not os.path.isdir(run_dir):
        what = "is a file, not a run folder" if os.path.exists(run_dir) else "not found"
        raise CheckpointError(f"run folder {run_dir} {what}; give the out_dir of a training run")
    weights = os.path.join(run_dir, "best.safetensors")
    if not os.path.isfile(weights):
        raise CheckpointError(f"{run_dir} has no best.safetensors; train first")
    cfg = read_model_config(os.path.join(run_dir, "config.json"))
    last = read_json_mapping(os.path.join(run_dir, "last.json"), "checkpoint record", ("step",))
    if not isinstance(last["step"], int) or isinstance(last["step"], bool) or last["step"] < 0:
        raise CheckpointError(f"checkpoint record {os.path.join(run_dir, 'last.json')} has no valid step "
                              f"({last['step']!r}); restore it or re-train")
    return weights, cfg, last


def _load_model(weights: str, cfg: dict, config_path: str):
    from prgflow.estimator import spec_from_config
    from prgflow.models import create_model_from_spec

    try:
        spec = spec_from_config(cfg)
        model = create_model_from_spec(spec)
    except (TypeError, ValueError, KeyError, PRGFlowError) as err:
        raise CheckpointError(f"model config {config_path} does not describe a network ({err}); restore it or re-train") from None
    load_weights(model, weights)
    return model.eval(), spec.in_channels == 1


def publish(run_dir: str, name: str, package_root: str, docs_root: str, n: int = 1000) -> list[dict]:
    """Evaluate the best weights of ``run_dir`` and write them as shipped model ``name``; returns the eval rows.

    Everything is checked (the run's files, the name, ``n``, the output folders) before the evaluation.
    """
    check_model_name(name)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InputError(f"--n {n!r}: the evaluation needs a positive number of pairs per set, e.g. 1000")
    weights, cfg, last = _read_run(run_dir)
    pkg = os.path.join(package_root, name)
    doc = os.path.join(docs_root, name)
    ensure_writable_dir(pkg, "--package-root")
    ensure_writable_dir(doc, "--docs-root")
    model, _grey = _load_model(weights, cfg, os.path.join(run_dir, "config.json"))
    cfg["trained_steps"] = last["step"]
    cfg["best_step"] = last.get("best_step")
    cfg["warm_start_steps"] = warm_start_steps(cfg.get("init_from", ""))
    # the whole lineage's log on one step axis: every recipe stage behind this run and, for a
    # continuation of a shipped model, that model's published log first (read before NAME is overwritten)
    lineage_log = chained_log(run_dir, _published_log_behind(run_dir, package_root, docs_root))
    plot = optional.available("matplotlib")
    if not plot:
        log.warning("%s; publishing without it", optional.missing_message("matplotlib", "the training-curve plot"))
    sets = [frozen_set(s, n) for s in SET_NAMES]
    gen = [frozen_set(s, n, source=GENERALISATION_SOURCE, seed=4242) for s in ("gamma1-clean", "gamma2-clean")]
    # the numbers the model ships with: errors only (timing is the machine's, not the model's)
    rows = [r.as_dict(timing=False) for r in evaluate(module_network(model, name), sets + gen, progress=False)]
    for d in (pkg, doc):
        os.makedirs(d, exist_ok=True)
        write_json_atomic(os.path.join(d, "config.json"), cfg)
        write_json_atomic(os.path.join(d, "eval.json"), rows)
    with atomic_path(os.path.join(pkg, "model.safetensors")) as tmp:
        shutil.copyfile(weights, tmp)
    write_log(lineage_log, os.path.join(doc, "train_log.csv"), CSV_FIELDS)
    if plot:
        with atomic_path(os.path.join(doc, "training_curve.png")) as tmp:
            plot_training_curve(os.path.join(doc, "train_log.csv"), tmp, name)
    return rows
