"""Training configuration: one typed dataclass, loaded from YAML.

Defaults are the paper's (Sec. III-A): Adam, learning rate 1e-4 without
decay, batch 32, supervised L2 on ``h``, early stopping on a validation split.

Every value is checked when the config is read, before any work: its type
(``lr: "fast"`` is refused; ``lr: 1e-4``, which PyYAML reads as a string, is
the number it spells), its range (``checkpoint_every: 0``, a negative learning
rate, ``max_steps: -5``) and its name (an unknown option is refused, with the
close names it may have meant).  Each message is one line naming the key and
the value.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import typing
from dataclasses import dataclass, field
from typing import Any, Callable

import yaml

from prgflow.data.pairs import resolve_gamma
from prgflow.errors import ConfigError, PRGFlowError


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
    max_steps: int | None = None  # None (left out) = epochs * steps_per_epoch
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


# option -> (rule, what the rule asks for); checked after each value has its type (see _coerce)
_RULES: dict[str, tuple[Callable[[Any], bool], str]] = {
    "lr": (lambda v: 0 < v <= 1, "a positive learning rate up to 1 (Adam diverges above), e.g. 0.0001"),
    "batch_size": (lambda v: v >= 1, "a positive number of pairs per step, e.g. 32"),
    "steps_per_epoch": (lambda v: v >= 1, "a positive number of steps"),
    "epochs": (lambda v: v >= 1, "a positive number of epochs"),
    "max_steps": (lambda v: v is None or v >= 1,
                  "a positive number of steps (leave max_steps out to train epochs x steps_per_epoch)"),
    "checkpoint_every": (lambda v: v >= 1, "a positive number of steps between checkpoints, e.g. 100"),
    "log_every": (lambda v: v >= 1, "a positive number of steps between log rows, e.g. 20"),
    "val_pairs": (lambda v: v >= 1, "a positive number of validation pairs"),
    "early_stopping_patience": (lambda v: v >= 1, "a positive number of epochs"),
    "warmup_steps": (lambda v: v >= 0, "0 (none) or a number of steps"),
    "stop_at_step": (lambda v: v >= 0, "0 (off) or a step"),
    "num_workers": (lambda v: v >= 0, "0 (load in the trainer) or a number of worker processes"),
    "threads": (lambda v: v >= 0, "0 (all cores) or a number of threads"),
    "seed": (lambda v: v >= 0, "a non-negative whole number"),
    "min_lr_ratio": (lambda v: 0 <= v <= 1, "a ratio in [0, 1]"),
    "weight_decay": (lambda v: 0 <= v <= 1, "0 (none) or a positive number up to 1, e.g. 0.0001"),
    "grad_clip": (lambda v: v >= 0, "0 (off) or a positive gradient norm"),
    "block_loss_weight": (lambda v: v >= 0, "a non-negative weight"),
    "da_strength": (lambda v: 0 <= v <= 3, "0 (no augmentation) up to 3 (1 = the paper's DA ranges, 3 = three times them)"),
    "max_minutes": (lambda v: v >= 0, "0 (no budget) or a number of minutes"),
    "ema_decay": (lambda v: 0 <= v < 1, "0 (off) or a decay in (0, 1), e.g. 0.999"),
    "out_dir": (lambda v: bool(v.strip()), "a run folder"),
    "component_loss_weights": (lambda v: len(v) in (0, 3, 4) and all(w >= 0 for w in v),
                               "[] (all 1) or 3 (4 with yaw) non-negative weights [s, tx, ty(, yaw)]"),
}


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _number(value: Any) -> float | None:
    """A YAML value read as a number, or None.  PyYAML reads ``1e-4`` (no dot) as a string, so a string
    that spells a number counts as that number; ``true`` / ``false`` are not numbers."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value.strip())
        except ValueError:
            return None
    return None


def _coerce(key: str, value: Any, kind: Any) -> Any:
    """``value`` as option ``key``'s type ``kind``; :class:`ConfigError` naming the key and the value."""
    if kind is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(f"training option {key}: {_shown(value)} is not true or false")
    if kind == (int | None) and value is None:
        return None
    if kind is int or kind == (int | None):
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        x = _number(value)
        if x is None or not math.isfinite(x) or x != int(x):
            raise ConfigError(f"training option {key}: {_shown(value)} is not a whole number")
        return int(x)
    if kind is float:
        x = _number(value)
        if x is None or not math.isfinite(x):
            raise ConfigError(f"training option {key}: {_shown(value)} is not a {'finite ' if x is not None else ''}number")
        return x
    if kind is str:
        if isinstance(value, str):
            return value
        raise ConfigError(f"training option {key}: {_shown(value)} is not a string (quote it in the YAML)")
    if kind == list[float]:
        xs = [_number(v) for v in value] if isinstance(value, (list, tuple)) else [None]
        if any(x is None or not math.isfinite(x) for x in xs):
            raise ConfigError(f"training option {key}: {_shown(value)} is not a list of numbers")
        return xs
    if kind == (list[float] | str):  # gamma: a name or three numbers
        return value if isinstance(value, str) else _coerce(key, value, list[float])
    if kind is dict:
        if isinstance(value, dict):
            return value
        raise ConfigError(f"training option {key}: {_shown(value)} is not a mapping")
    raise AssertionError(f"no rule for the type {kind} of option {key}")  # a new option needs one


def unknown_option_message(key: Any, known: set[str]) -> str:
    """``unknown training option 'lrr'; did you mean 'lr'?`` (or the known options when nothing is close)."""
    close = difflib.get_close_matches(str(key), sorted(known), n=3, cutoff=0.6)
    hint = f"did you mean {' or '.join(repr(c) for c in close)}?" if close else f"known options: {', '.join(sorted(known))}"
    return f"unknown training option {_shown(key)}; {hint}"


def check_options(d: dict) -> dict:
    """The options of ``d`` with their types made right (``lr: 1e-4`` read as a string becomes 1e-4) and
    each value in its range; :class:`ConfigError` names the first bad key and its value."""
    hints = typing.get_type_hints(TrainConfig)
    known = set(hints)
    out = {}
    for key, value in d.items():
        if key not in known:
            raise ConfigError(unknown_option_message(key, known))
        rule = _RULES.get(key)
        try:
            v = _coerce(key, value, hints[key])
        except ConfigError as err:
            raise ConfigError(f"{err}; give {rule[1]}" if rule else str(err)) from None
        if rule is not None and not rule[0](v):
            raise ConfigError(f"training option {key}: {_shown(value)} is out of range; give {rule[1]}")
        out[key] = v
    return out


def config_from_dict(d: dict) -> TrainConfig:
    """A checked :class:`TrainConfig`; every bad value is a one-line :class:`ConfigError` naming its key."""
    if not isinstance(d, dict):
        raise ConfigError(f"training options must be a mapping of option: value, not {type(d).__name__}")
    cfg = TrainConfig(**check_options(d))
    try:
        cfg.gamma_values  # validate early
    except PRGFlowError as err:
        raise ConfigError(f"training option gamma: {err}") from None
    if cfg.lr_schedule not in ("constant", "cosine", "onecycle"):
        raise ConfigError(f"training option lr_schedule: {cfg.lr_schedule!r}; use constant, cosine or onecycle")
    from prgflow.losses.transforms import NETWORK_INPUTS
    from prgflow.models.budget import budget_params
    from prgflow.models.warpconfig import parse_warps
    from prgflow.models.zoo import ARCHS, check_resolution

    if cfg.arch not in ARCHS:
        raise ConfigError(f"training option arch: {cfg.arch!r} is unknown; choose one of {', '.join(ARCHS)}")
    for key, check in (("size", budget_params), ("warps", parse_warps), ("resolution", check_resolution)):
        try:
            check(getattr(cfg, key))
        except PRGFlowError as err:
            raise ConfigError(f"training option {key}: {err}") from None
    if cfg.extra.get("input", "I") not in NETWORK_INPUTS:
        raise ConfigError(f"training option extra.input: {cfg.extra['input']!r}; use one of {', '.join(NETWORK_INPUTS)}")
    return cfg


def read_yaml_mapping(path: str) -> dict:
    """The mapping of options in YAML file ``path``; :class:`ConfigError` naming the file otherwise."""
    if os.path.isdir(path):
        raise ConfigError(f"training config {path} is a folder; give a YAML file of options")
    if not os.path.isfile(path):
        raise ConfigError(f"training config not found: {path}")
    try:
        with open(path, encoding="utf-8") as f:
            d = yaml.safe_load(f)
    except yaml.YAMLError as err:
        raise ConfigError(f"{path} is not valid YAML ({' '.join(str(err).split())})") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"cannot read training config {path} ({err})") from None
    if d is None:
        raise ConfigError(f"{path} holds no options (it is empty); write the options to train with, "
                          "e.g. as in configs/resnet4-t2s2-large.yaml")
    if not isinstance(d, dict):
        raise ConfigError(f"{path} must hold a mapping of option: value, not a YAML {type(d).__name__}")
    return d


def load_config(path: str, overrides: dict | None = None) -> TrainConfig:
    """One run's config; a recipe with ``stages`` is read by ``prgflow.training.recipe.load_recipe``."""
    d = read_yaml_mapping(path)
    if "stages" in d:
        raise ConfigError(f"{path} is a multi-stage recipe (it has 'stages'); read it with "
                          "prgflow.training.recipe.load_recipe, or run it with `prgflow train`")
    d.update(overrides or {})
    try:
        return config_from_dict(d)
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from None


def checked(cfg: TrainConfig) -> TrainConfig:
    """``cfg`` checked as a config file is (for a :class:`TrainConfig` built in code)."""
    return config_from_dict(cfg.to_dict())
