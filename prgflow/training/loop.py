"""The training loop: ``train(cfg)``; resumable, DDP-aware, logged.

Resumption is exact: batches are a pure function of ``(seed, rank, step)``
(``prgflow.data.stream.StepBatches``), and model, optimiser and scheduler
states come back from the newest intact checkpoint (``prgflow.training.checkpoint``).
Under ``torchrun`` (``WORLD_SIZE`` > 1) the model is wrapped in PyTorch's
``DistributedDataParallel`` (gloo on CPU, nccl on CUDA); each rank draws its
own batches, rank 0 writes logs and checkpoints.

The run folder is protected (``prgflow.training.run_folder``): a fresh run
needs a new or empty folder (``overwrite`` deletes an earlier run first), and
rank 0 holds the folder's run lock (``prgflow.training.run_lock``) while it
trains.  Everything that can be refused (the folder, the warm-start weights,
the loss, the image sources) is checked before the folder is touched.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import logging
import math
import os
import time

import torch
import torch.distributed as dist
from torch.utils.data import DataLoader

from prgflow import optional
from prgflow.data.frozen import frozen_set
from prgflow.data.sources import build_source
from prgflow.data.stream import StepBatches, StreamConfig
from prgflow.errors import CheckpointError, ConfigError
from prgflow.estimators.network import module_network
from prgflow.evaluation.evaluate import evaluate
from prgflow.io_utils import write_json_atomic, write_text_atomic
from prgflow.losses.transforms import network_input
from prgflow.models import count_params, create_model
from prgflow.training.checkpoint import has_checkpoint, load_checkpoint, load_weights, save_checkpoint, save_weights
from prgflow.training.config import TrainConfig, checked
from prgflow.training.ema import WeightAverage
from prgflow.training.losses_hook import supervised_block_loss
from prgflow.training.run_folder import check_fresh_folder, clear_run
from prgflow.training.run_lock import run_lock
from prgflow.training.schedule import SCHEDULES

log = logging.getLogger(__name__)

CSV_FIELDS = ("step", "epoch", "loss", "lr", "pairs_per_s", "elapsed_s", "val_e_scale", "val_e_trans")


def _dist_info() -> tuple[int, int]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    return rank, world


def _validation_gamma_name(cfg: TrainConfig) -> str:
    g = cfg.gamma_values
    return "gamma2-clean" if g[0] > 0.3 else "gamma1-clean"


def build_loss(cfg: TrainConfig):
    """``(preds, target, batch_uint8, model) -> loss``: supervised, or from prgflow.losses."""
    if cfg.loss == "supervised":

        def loss_fn(preds, target, _x, model):
            return supervised_block_loss(preds, target, model.component_masks(), cfg.block_loss_weight,
                                         cfg.component_loss_weights)

        return loss_fn
    from prgflow.losses import build_training_loss

    return build_training_loss(cfg)


def _row_step(row: dict) -> int | None:
    try:
        return int(float(row.get("step") or ""))
    except ValueError:
        return None


def prepare_log(path: str, start_step: int) -> int:
    """Make ``path`` a log of :data:`CSV_FIELDS` that holds no row after ``start_step``; returns the rows dropped.

    A log that needs nothing dropped is left as it is (the run appends to it); otherwise the rows kept
    are written to a new file that replaces the old one atomically (never truncated in place).  Rows
    after ``start_step`` belong to the interval a crash lost (they are logged again); a row cut short
    by a crash, or one that cannot be read, is dropped with them.
    """
    header = ",".join(CSV_FIELDS) + "\r\n"
    if not os.path.isfile(path) or os.path.getsize(path) == 0:
        write_text_atomic(path, header)
        return 0
    with open(path, newline="", encoding="utf-8", errors="replace") as f:
        text = f.read()
    cut = 0 if text.endswith("\n") else 1  # the last line has no end: a crash cut it short
    if cut:
        text = text[: text.rfind("\n") + 1]
    reader = csv.DictReader(io.StringIO(text))
    rows = list(reader)
    kept = [r for r in rows if (s := _row_step(r)) is not None and s <= start_step and None not in r]
    if not cut and tuple(reader.fieldnames or ()) == CSV_FIELDS and len(kept) == len(rows):
        return 0
    out = io.StringIO()
    w = csv.DictWriter(out, fieldnames=CSV_FIELDS, extrasaction="ignore")
    w.writeheader()
    for r in kept:
        w.writerow({k: r.get(k) or "" for k in CSV_FIELDS})
    write_text_atomic(path, out.getvalue())
    return len(rows) - len(kept) + cut


class _CsvLog:
    """CSV of the run, appended to; on resume, rows logged after the resumed step are dropped first
    (:func:`prepare_log`)."""

    def __init__(self, path: str, start_step: int) -> None:
        dropped = prepare_log(path, start_step)
        if dropped:
            log.info("%s: dropped %d rows logged after step %d (logged again)", path, dropped, start_step)
        self.f = open(path, "a", newline="", encoding="utf-8")
        self.w = csv.DictWriter(self.f, fieldnames=CSV_FIELDS)

    def row(self, **kw) -> None:
        self.w.writerow({k: kw.get(k, "") for k in CSV_FIELDS})
        self.f.flush()

    def close(self) -> None:
        self.f.close()


def _fresh_state() -> dict:
    return {"best_val": math.inf, "best_step": -1, "epochs_without_improvement": 0, "stopped_early": False}


def train(cfg: TrainConfig, resume: bool = False, progress: bool = True, overwrite: bool = False) -> dict:
    """Train (or resume) one model; returns the final state (what ``last.json`` records, plus ``finished``).

    ``resume``: continue from the newest intact checkpoint in ``cfg.out_dir`` (a folder with none starts
    afresh in place).  Otherwise ``cfg.out_dir`` must be new or empty, or hold a run that ``overwrite``
    deletes first (its files only).  Raises :class:`prgflow.errors.PRGFlowError` before touching the
    folder when anything is wrong.
    """
    cfg = checked(cfg)
    if resume and overwrite:
        raise ConfigError("resume and overwrite exclude each other: continue the run, or delete it and start over")
    rank, world = _dist_info()
    is_main = rank == 0
    # every rank reads the folder before any rank writes (the process group below is a rendezvous)
    to_clear = [] if resume else check_fresh_folder(cfg.out_dir, overwrite)
    resuming = resume and has_checkpoint(cfg.out_dir)
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    device = torch.device(f"cuda:{rank % torch.cuda.device_count()}" if torch.cuda.is_available() else "cpu")
    torch.manual_seed(cfg.seed)
    in_ch = 1 if cfg.grey else 3
    model = create_model(cfg.arch, cfg.size, cfg.warps, in_ch, cfg.inverse_compositional,
                         resolution=cfg.resolution).to(device)
    model.detach_warps = cfg.detach_warps
    if cfg.init_from and not resuming:
        try:
            load_weights(model, cfg.init_from)
        except CheckpointError as err:
            raise CheckpointError(f"init_from: {err}") from None
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    total = cfg.total_steps  # the schedule's length
    factor = SCHEDULES.get(cfg.lr_schedule)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: factor(s, total, cfg.warmup_steps, cfg.min_lr_ratio))
    average = WeightAverage(model, cfg.ema_decay) if cfg.ema_decay else None
    loss_fn = build_loss(cfg)
    build_source(cfg.source)  # a bad image source is refused now, not at the first batch
    val = frozen_set(_validation_gamma_name(cfg), cfg.val_pairs, source=cfg.val_source, seed=cfg.seed + 77)
    with run_lock(cfg.out_dir) if is_main else contextlib.nullcontext():
        if is_main and not resume:  # again, now that no other trainer can write here
            to_clear = check_fresh_folder(cfg.out_dir, overwrite)
        if is_main and to_clear:
            gone = clear_run(cfg.out_dir)
            log.warning("%s: deleted the earlier run (%d files: %s) to start over (overwrite)",
                        cfg.out_dir, len(gone), ", ".join(gone[:4]) + (", ..." if len(gone) > 4 else ""))
        state, step = _fresh_state(), 0
        if resuming:
            state.update(load_checkpoint(cfg.out_dir, model, opt, sched, average.model if average else None))
            step = int(state["step"])
            log.info("resumed %s at step %d", cfg.out_dir, step)
        elif resume:
            log.info("nothing to resume in %s; starting fresh", cfg.out_dir)
        return _run(cfg, model, opt, sched, average, loss_fn, val, state, step, device, progress)


def _run(cfg: TrainConfig, model, opt, sched, average, loss_fn, val, state: dict, step: int, device, progress: bool) -> dict:
    """The loop itself, from ``step`` to ``cfg.end_step``: train, log, validate, checkpoint."""
    rank, world = _dist_info()
    is_main = rank == 0
    end = cfg.end_step  # where this run ends (stop_at_step, else total)
    ddp_model = torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model
    os.makedirs(cfg.out_dir, exist_ok=True)
    if is_main:
        spec = model.spec
        write_json_atomic(
            os.path.join(cfg.out_dir, "config.json"),
            {**cfg.to_dict(), "model_name": spec.name, "widths": dataclasses.asdict(spec.widths)},
        )
    csv_log = _CsvLog(os.path.join(cfg.out_dir, "train_log.csv"), step) if is_main else None
    tb = None
    if is_main and cfg.tensorboard and not optional.available("tensorboard"):
        log.warning("%s; training goes on without it (or set tensorboard: false)",
                    optional.missing_message("tensorboard", "TensorBoard logging"))
    elif is_main and cfg.tensorboard:
        from torch.utils.tensorboard import SummaryWriter

        tb = SummaryWriter(os.path.join(cfg.out_dir, "tb"))
    stream = StepBatches(
        StreamConfig(
            source=cfg.source, gamma=cfg.gamma_values, da_strength=cfg.da_strength, grey=cfg.grey,
            batch_size=cfg.batch_size, seed=cfg.seed, rank=rank,
        )
    )
    loader = DataLoader(
        stream, batch_size=None, sampler=range(step, end), num_workers=cfg.num_workers,
        persistent_workers=cfg.num_workers > 0, prefetch_factor=4 if cfg.num_workers else None,
    )
    bar = None
    if progress and is_main:
        from tqdm import tqdm

        bar = tqdm(total=end, initial=step, desc=os.path.basename(cfg.out_dir.rstrip("/")), unit="step", dynamic_ncols=True)
    t_start = time.time()
    t_window, pairs_window, loss_acc, n_acc = time.time(), 0, 0.0, 0
    model.train()
    try:
        for x_u8, target in loader:
            x = network_input(x_u8.to(device).float().div_(255.0), cfg.extra.get("input", "I"))  # Z(I) inputs: Table DiffInputs
            target = target.to(device)
            preds = ddp_model(x)
            loss = loss_fn(preds, target, x, model)
            if not torch.isfinite(loss):
                raise ConfigError(f"loss became {loss.item()} at step {step}; lower the learning rate")
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.grad_clip:
                torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
            opt.step()
            sched.step()
            step += 1
            if average is not None:
                average.update(model, step)
            loss_acc += loss.item()
            n_acc += 1
            pairs_window += x.shape[0] * world
            if bar is not None:
                bar.update(1)
            if step % cfg.log_every == 0 or step == end:
                now = time.time()
                pps = pairs_window / max(now - t_window, 1e-9)
                mean_loss = loss_acc / max(n_acc, 1)
                if bar is not None:
                    bar.set_postfix(loss=f"{mean_loss:.4g}", pairs_s=f"{pps:.0f}")
                if csv_log:
                    csv_log.row(step=step, epoch=step / cfg.steps_per_epoch, loss=mean_loss,
                                lr=sched.get_last_lr()[0], pairs_per_s=pps, elapsed_s=now - t_start)
                if tb:
                    tb.add_scalar("train/loss", mean_loss, step)
                    tb.add_scalar("train/lr", sched.get_last_lr()[0], step)
                t_window, pairs_window, loss_acc, n_acc = now, 0, 0.0, 0
            stop = False
            if step % cfg.steps_per_epoch == 0 or step == end:
                scored = average.model if average is not None else model  # what best.safetensors keeps
                row = evaluate(module_network(scored, "validation"), [val], progress=False)[0].as_dict()
                score = row["e_scale"] + row["e_trans"]
                if score < state["best_val"]:
                    state.update(best_val=score, best_step=step, epochs_without_improvement=0)
                    if is_main:
                        save_weights(scored, os.path.join(cfg.out_dir, "best.safetensors"), {"step": step})
                else:
                    state["epochs_without_improvement"] += 1
                state["last_val"] = {"e_scale": row["e_scale"], "e_trans": row["e_trans"]}
                if csv_log:
                    csv_log.row(step=step, epoch=step / cfg.steps_per_epoch, val_e_scale=row["e_scale"],
                                val_e_trans=row["e_trans"], elapsed_s=time.time() - t_start)
                if tb:
                    tb.add_scalar("val/e_scale", row["e_scale"], step)
                    tb.add_scalar("val/e_trans", row["e_trans"], step)
                log.info("step %d: val e_scale %.2f e_trans %.2f", step, row["e_scale"], row["e_trans"])
                if state["epochs_without_improvement"] >= cfg.early_stopping_patience:
                    state["stopped_early"] = True
                    stop = True
            out_of_time = cfg.max_minutes and (time.time() - t_start) / 60 > cfg.max_minutes
            if is_main and (step % cfg.checkpoint_every == 0 or stop or step == end or out_of_time):
                state["params"] = count_params(model)
                save_checkpoint(cfg.out_dir, step, model, opt, sched, state,
                                average=average.model if average is not None else None)
            if stop or out_of_time:
                break
    finally:
        if bar is not None:
            bar.close()
        if csv_log:
            csv_log.close()
        if tb:
            tb.close()
    state["step"] = step
    state["finished"] = step >= end or state["stopped_early"]
    return state
