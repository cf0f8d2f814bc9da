"""The training loop: ``train(cfg)``; resumable, DDP-aware, logged.

Resumption is exact: batches are a pure function of ``(seed, rank, step)``
(``prgflow.data.stream.StepBatches``), and model, optimiser and scheduler
states come back from the last checkpoint (``prgflow.training.checkpoint``).
Under ``torchrun`` (``WORLD_SIZE`` > 1) the model is wrapped in PyTorch's
``DistributedDataParallel`` (gloo on CPU, nccl on CUDA); each rank draws its
own batches, rank 0 writes logs and checkpoints.
"""

from __future__ import annotations

import csv
import dataclasses
import logging
import math
import os
import time

import torch
import torch.distributed as dist
from torch.utils.data import DataLoader

from prgflow.data.frozen import frozen_set
from prgflow.data.stream import StepBatches, StreamConfig
from prgflow.errors import ConfigError
from prgflow.evaluation.deep import evaluate_model
from prgflow.io_utils import write_json_atomic
from prgflow.losses.transforms import network_input
from prgflow.models import count_params, create_model
from prgflow.training.checkpoint import load_checkpoint, load_weights, read_last, save_checkpoint, save_weights
from prgflow.training.config import TrainConfig
from prgflow.training.ema import WeightAverage
from prgflow.training.losses_hook import supervised_block_loss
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
    try:
        from prgflow.losses import build_training_loss  # provided by the losses package
    except ImportError as err:
        raise ConfigError(f"loss {cfg.loss!r} needs prgflow.losses.build_training_loss ({err})") from None
    return build_training_loss(cfg)


class _CsvLog:
    """CSV of the run; on resume, rows logged after the resumed step are dropped
    (they belong to the interval the crash lost and are logged again)."""

    def __init__(self, path: str, resume: bool, start_step: int) -> None:
        self.path = path
        kept = []
        if resume and os.path.isfile(path):
            with open(path, newline="", encoding="utf-8") as f:
                kept = [r for r in csv.DictReader(f) if r.get("step") and int(float(r["step"])) <= start_step]
        self.f = open(path, "w", newline="", encoding="utf-8")
        self.w = csv.DictWriter(self.f, fieldnames=CSV_FIELDS)
        self.w.writeheader()
        for r in kept:
            self.w.writerow({k: r.get(k, "") for k in CSV_FIELDS})
        self.f.flush()

    def row(self, **kw) -> None:
        self.w.writerow({k: kw.get(k, "") for k in CSV_FIELDS})
        self.f.flush()

    def close(self) -> None:
        self.f.close()


def train(cfg: TrainConfig, resume: bool = False, progress: bool = True) -> dict:
    """Train (or resume) one model; returns the final state dict written to ``last.json``."""
    rank, world = _dist_info()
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
    if cfg.init_from and not (resume and read_last(cfg.out_dir)):
        load_weights(model, cfg.init_from)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    total = cfg.total_steps  # the schedule's length
    end = cfg.end_step  # where this run ends (stop_at_step, else total)
    factor = SCHEDULES.get(cfg.lr_schedule)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: factor(s, total, cfg.warmup_steps, cfg.min_lr_ratio))
    state = {"best_val": math.inf, "best_step": -1, "epochs_without_improvement": 0, "stopped_early": False}
    step = 0
    average = WeightAverage(model, cfg.ema_decay) if cfg.ema_decay else None
    if resume and read_last(cfg.out_dir):
        state.update(load_checkpoint(cfg.out_dir, model, opt, sched, average.model if average else None))
        step = int(state["step"])
        log.info("resumed %s at step %d", cfg.out_dir, step)
    elif resume:
        log.info("nothing to resume in %s; starting fresh", cfg.out_dir)
    ddp_model = torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model
    loss_fn = build_loss(cfg)
    is_main = rank == 0
    os.makedirs(cfg.out_dir, exist_ok=True)
    if is_main:
        spec = model.spec
        write_json_atomic(
            os.path.join(cfg.out_dir, "config.json"),
            {**cfg.to_dict(), "model_name": spec.name, "widths": dataclasses.asdict(spec.widths)},
        )
    csv_log = _CsvLog(os.path.join(cfg.out_dir, "train_log.csv"), resume, step) if is_main else None
    tb = None
    if is_main and cfg.tensorboard:
        try:
            from torch.utils.tensorboard import SummaryWriter

            tb = SummaryWriter(os.path.join(cfg.out_dir, "tb"))
        except ImportError:
            tb = None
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
    val = frozen_set(_validation_gamma_name(cfg), cfg.val_pairs, source=cfg.val_source, seed=cfg.seed + 77)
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
                row = evaluate_model(scored, [val], cfg.grey)[0]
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
