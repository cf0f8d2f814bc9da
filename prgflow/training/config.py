"""Training configuration: one typed dataclass, loaded from YAML.

Defaults are the paper's (Sec. III-A): Adam, learning rate 1e-4 without
decay, batch 32, supervised L2 on ``h``, early stopping on a validation split.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field

import yaml

from prgflow.data.pairs import resolve_gamma
from prgflow.errors import ConfigError


@dataclass
class TrainConfig:
    # the network
    arch: str = "resnet"
    size: str = "large"
    warps: str = "Tx2,Sx2"
    grey: bool = True
    inverse_compositional: bool = True
    resolution: int = 128  # the blocks' working resolution: 128 px (paper) or 64 px (the "-half" variant)
    # the data (prgflow.data.sources spec strings)
    source: str = "embedded:train+procedural"
    val_source: str = "procedural-val"
    val_pairs: int = 256
    gamma: list[float] | str = "gamma1"
    da_strength: float = 0.0
    # the optimisation
    batch_size: int = 32
    lr: float = 1e-4
    lr_schedule: str = "constant"  # constant | cosine | onecycle
    warmup_steps: int = 0
    min_lr_ratio: float = 0.02
    weight_decay: float = 0.0
    grad_clip: float = 0.0
    loss: str = "supervised"  # supervised L2, or a photometric shorthand (prgflow.losses)
    block_loss_weight: float = 0.5  # weight of intermediate blocks' losses (final block: 1)
    # per-component weights of the squared error [s, tx, ty(, yaw)] ([] = all 1); 2.0 on s makes the L2
    # weigh errors as the metric's paper px do (E_scale = 90.5 |ds|, E_trans = 64 |dt|; 90.5^2 / 64^2 = 2)
    component_loss_weights: list[float] = field(default_factory=list)
    # exponential moving average of the weights (prgflow.training.ema; 0 = off, e.g. 0.999): validation,
    # best.safetensors and so what `prgflow publish` ships are the averaged weights
    ema_decay: float = 0.0
    # stop the gradient at each block's input warp: a block learns from its own loss only, not from
    # the later blocks' losses through the warps it sets (prgflow.models.stack; training only)
    detach_warps: bool = False
    # the schedule
    steps_per_epoch: int = 500
    epochs: int = 100
    max_steps: int = 0  # 0 = epochs * steps_per_epoch
    max_minutes: float = 0.0  # wall-clock budget for this invocation (0 = none)
    # end the run at this step while the schedule still spans max_steps (0 = run to max_steps): how a
    # recipe reproduces a shipped run that a time budget stopped early (prgflow.training.recipe)
    stop_at_step: int = 0
    early_stopping_patience: int = 10  # epochs without validation improvement
    checkpoint_every: int = 100  # steps
    log_every: int = 20
    # bookkeeping
    seed: int = 0
    out_dir: str = "runs/default"
    num_workers: int = 0
    threads: int = 0  # torch threads (0 = all cores)
    init_from: str = ""  # warm start from a checkpoint/weights file
    tensorboard: bool = True
    extra: dict = field(default_factory=dict)

    @property
    def gamma_values(self) -> tuple[float, float, float]:
        return resolve_gamma(self.gamma)

    @property
    def total_steps(self) -> int:
        """The schedule's length (the learning-rate schedule spans it)."""
        return self.max_steps or self.epochs * self.steps_per_epoch

    @property
    def end_step(self) -> int:
        """The step this run ends at: ``stop_at_step`` when set, else the schedule's end."""
        return min(self.stop_at_step, self.total_steps) if self.stop_at_step > 0 else self.total_steps

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def config_from_dict(d: dict) -> TrainConfig:
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise ConfigError(f"unknown training option(s) {unknown}; known: {sorted(names)}")
    cfg = TrainConfig(**d)
    cfg.gamma_values  # validate early
    if cfg.lr_schedule not in ("constant", "cosine", "onecycle"):
        raise ConfigError(f"lr_schedule must be constant, cosine or onecycle, not {cfg.lr_schedule!r}")
    from prgflow.models.zoo import check_resolution

    check_resolution(cfg.resolution)
    if cfg.batch_size < 1 or cfg.steps_per_epoch < 1:
        raise ConfigError("batch_size and steps_per_epoch must be positive")
    if not 0.0 <= cfg.ema_decay < 1.0:
        raise ConfigError(f"ema_decay must be 0 (off) or lie in (0, 1), e.g. 0.999, not {cfg.ema_decay}")
    if any(not (w >= 0) for w in cfg.component_loss_weights):
        raise ConfigError(f"component_loss_weights must be non-negative numbers, not {cfg.component_loss_weights}")
    if cfg.stop_at_step < 0:
        raise ConfigError(f"stop_at_step must be 0 (off) or a step, not {cfg.stop_at_step}")
    return cfg


def read_yaml_mapping(path: str) -> dict:
    if not os.path.isfile(path):
        raise ConfigError(f"training config not found: {path}")
    with open(path, encoding="utf-8") as f:
        try:
            d = yaml.safe_load(f) or {}
        except yaml.YAMLError as err:
            raise ConfigError(f"{path} is not valid YAML: {err}") from None
    if not isinstance(d, dict):
        raise ConfigError(f"{path} must hold a mapping of options")
    return d


def load_config(path: str, overrides: dict | None = None) -> TrainConfig:
    """One run's config; a recipe with ``stages`` is read by ``prgflow.training.recipe.load_recipe``."""
    d = read_yaml_mapping(path)
    if "stages" in d:
        raise ConfigError(f"{path} is a multi-stage recipe (it has 'stages'); read it with "
                          "prgflow.training.recipe.load_recipe, or run it with `prgflow train`")
    d.update(overrides or {})
    return config_from_dict(d)
