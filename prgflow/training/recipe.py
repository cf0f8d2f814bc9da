"""Training recipes: a base run and the continuation stages that made a shipped model.

Most shipped weights are a base run continued a few times, each continuation warm-started from the
previous stage's best weights with its own learning rate, schedule length and seed.  A config's
``stages:`` list holds each continuation's own options, so one command re-trains the model from
scratch (``prgflow train configs/NAME.yaml``)::

    lr: 0.0005          # the base run (stage 1): every TrainConfig option
    max_steps: 5000
    stages:             # stage 2, 3, ...: what differs from the base
      - {lr: 0.0003, warmup_steps: 100, max_steps: 7000}
      - {lr: 0.0002, warmup_steps: 100, max_steps: 5000, seed: 3}

Stage k (k >= 2) inherits every option of the base but ``stop_at_step``; its own entries win; its ``init_from`` is stage
k-1's ``best.safetensors`` (what ``prgflow publish`` ships) and its ``out_dir`` is
``OUT_DIR/stage-k``.  Overrides (``--set``) apply to the base and to every option a stage inherits,
not to a stage's own entries.  A stage stopped by ``max_minutes`` ends the chain there (``--resume``
continues it and then the rest); stages already finished are skipped on resume.
"""

from __future__ import annotations

import os
from typing import Callable

from prgflow.errors import CheckpointError, ConfigError
from prgflow.training.checkpoint import read_last
from prgflow.training.config import TrainConfig, config_from_dict, read_yaml_mapping

# options a stage may not set: the chain sets them
CHAINED_OPTIONS = ("init_from", "out_dir")
# options a stage does not inherit: they describe one run (where a time budget stopped it)
OWN_OPTIONS = ("stop_at_step",)


def stage_dir(base_out_dir: str, k: int) -> str:
    """Stage k's run folder (k = 1 is the base run itself)."""
    return base_out_dir if k == 1 else os.path.join(base_out_dir, f"stage-{k}")


def recipe_from_dict(d: dict, overrides: dict | None = None) -> list[TrainConfig]:
    """The stages' configs, in order (stage 1 first)."""
    if not isinstance(d, dict):
        raise ConfigError(f"a recipe must be a mapping of options, not {type(d).__name__}")
    d = dict(d)
    stages = d.pop("stages", None) or []
    if not isinstance(stages, list) or not all(isinstance(s, dict) for s in stages):
        raise ConfigError("'stages' must be a list of option mappings, one per continuation stage")
    base = {**d, **(overrides or {})}
    cfgs = [config_from_dict(base)]
    for k, own in enumerate(stages, start=2):
        chained = sorted(set(own) & set(CHAINED_OPTIONS))
        if chained:
            raise ConfigError(f"stage {k} sets {chained}; a stage starts from the previous stage's best weights "
                              "and writes into OUT_DIR/stage-K")
        opts = {**{key: v for key, v in base.items() if key not in OWN_OPTIONS}, **own}
        opts["init_from"] = os.path.join(cfgs[-1].out_dir, "best.safetensors")
        opts["out_dir"] = stage_dir(cfgs[0].out_dir, k)
        try:
            cfgs.append(config_from_dict(opts))
        except ConfigError as err:
            raise ConfigError(f"stage {k}: {err}") from None
    return cfgs


def load_recipe(path: str, overrides: dict | None = None) -> list[TrainConfig]:
    """A YAML config's stages (a config without ``stages`` is a one-stage recipe); a bad value is a
    :class:`ConfigError` naming the file, the key and the value."""
    d = read_yaml_mapping(path)
    try:
        return recipe_from_dict(d, overrides)
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from None


def finished_step(cfg: TrainConfig) -> int | None:
    """The last step of a run of ``cfg`` in ``cfg.out_dir`` that reached its end (or stopped early), else None."""
    try:
        last = read_last(cfg.out_dir)
    except CheckpointError:  # damaged: not finished; resuming falls back to an intact checkpoint
        return None
    step = last.get("step") if last is not None else None
    if not isinstance(step, int) or isinstance(step, bool):
        return None
    return step if step >= cfg.end_step or last.get("stopped_early") else None


def stage_finished(cfg: TrainConfig) -> bool:
    """Whether ``cfg.out_dir`` holds a run of ``cfg`` that reached its end (or stopped early)."""
    return finished_step(cfg) is not None


def run_recipe(
    cfgs: list[TrainConfig],
    train_fn: Callable[..., dict],
    resume: bool = False,
    progress: bool = True,
    report: Callable[[int, TrainConfig, dict | None], None] | None = None,
    overwrite: bool = False,
) -> list[dict]:
    """Train the stages in order; returns the state of each stage that ran (or was skipped: ``None``).

    Stops after a stage that did not finish (a time budget): the rest need its best weights.
    ``overwrite``: each stage deletes an earlier run in its folder first (``train(..., overwrite=True)``).
    """
    states: list[dict] = []
    for k, cfg in enumerate(cfgs, start=1):
        done = finished_step(cfg) if resume else None
        if done is not None:
            states.append({"skipped": True, "step": done, "finished": True})
            if report:
                report(k, cfg, None)
            continue
        state = train_fn(cfg, resume=resume, progress=progress, overwrite=overwrite)
        states.append(state)
        if report:
            report(k, cfg, state)
        if not state.get("finished"):
            break
    return states


__all__ = ["finished_step", "load_recipe", "recipe_from_dict", "run_recipe", "stage_dir", "stage_finished"]
