"""``prgflow train CONFIG.yaml``: train a network (``--resume`` continues exactly).

A config with ``stages:`` is a recipe: the base run, then each continuation stage warm-started
from the previous stage's best weights (``prgflow.training.recipe``); the shipped models' configs
are recipes, so ``prgflow train configs/NAME.yaml`` re-trains NAME from scratch.

The run folder (``out_dir``, or ``--out-dir``) must be new or empty: a folder that holds a run is
refused unless ``--resume`` continues it or ``--overwrite`` deletes it first (its files only), and
``--resume`` refuses a folder that holds no run.  While a trainer uses a folder it holds the
folder's lock (``train.lock``), so a second trainer on it is refused.  The config's values, the
folder and ``--set`` are all checked before any training starts.

Several GPUs or machines: ``torchrun --nproc-per-node N -m prgflow.cli.main train CONFIG.yaml``
(PyTorch DistributedDataParallel; gloo on CPU, nccl on CUDA).
"""

from __future__ import annotations

import argparse
import math
import os

import yaml

from prgflow.cli.options import add_json_option, write_json_result


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train a network from a YAML config", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("config", help="YAML file of prgflow.training.TrainConfig options")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--resume", action="store_true", help="continue from the newest intact checkpoint in out_dir")
    mode.add_argument("--overwrite", action="store_true",
                      help="start over in an out_dir that holds a run: delete that run's files first")
    p.add_argument("--out-dir", help="override out_dir")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any option, e.g. --set lr=3e-4 --set max_steps=2000 (YAML values)")
    p.add_argument("--stages", type=int, metavar="K",
                   help="run only the first K stages of a recipe (1: the base run alone)")
    p.add_argument("--no-progress", action="store_true")
    add_json_option(p, "the run: folder, final step, best validation error, checkpoint paths, one entry per stage")
    p.set_defaults(func=run)


def parse_overrides(items: list[str]) -> dict:
    """``--set KEY=VALUE`` items as options (values read as YAML), each checked like a config file's."""
    from prgflow.errors import ConfigError
    from prgflow.training.config import check_options

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set needs KEY=VALUE, got {item!r}")
        try:
            out[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError:
            raise ConfigError(f"--set {item}: the value is not valid YAML; quote it") from None
    try:
        check_options(out)
    except ConfigError as err:
        raise ConfigError(f"--set: {err}") from None
    return out


def _px(value) -> str:
    return f"{value:.2f} px" if isinstance(value, (int, float)) and math.isfinite(value) else "none yet"


def _report(n_stages: int):
    def report(k: int, cfg, state: dict | None) -> None:
        label = f"stage {k}/{n_stages}: " if n_stages > 1 else ""
        if state is None:
            print(f"{label}already finished in {cfg.out_dir}; skipped")
            return
        end = ("stopped early: validation did not improve for early_stopping_patience epochs" if state.get("stopped_early")
               else "finished" if state["finished"] else "budget reached; --resume continues")
        print(f"{label}stopped at step {state['step']} ({end}); best validation E_scale+E_trans "
              f"{_px(state.get('best_val'))} at step {state.get('best_step')}; out: {cfg.out_dir}")

    return report


def run(args: argparse.Namespace) -> int:
    from prgflow.errors import ConfigError
    from prgflow.training import train
    from prgflow.training.recipe import load_recipe, run_recipe
    from prgflow.training.run_folder import check_fresh_folder, check_resumable_folder

    overrides = parse_overrides(args.set)
    if args.out_dir is not None:
        if not args.out_dir.strip():
            raise ConfigError("--out-dir is empty; give the run folder")
        overrides["out_dir"] = args.out_dir
    cfgs = load_recipe(args.config, overrides)
    if args.stages is not None:
        if not 1 <= args.stages <= len(cfgs):
            raise ConfigError(f"--stages must be between 1 and {len(cfgs)} (the recipe's stages), not {args.stages}")
        cfgs = cfgs[: args.stages]
    # the folder is checked before any work (train checks it again, holding the run lock)
    if args.resume:
        check_resumable_folder(cfgs[0].out_dir)
    else:
        check_fresh_folder(cfgs[0].out_dir, args.overwrite)
    states = run_recipe(cfgs, train, resume=args.resume, progress=not args.no_progress, report=_report(len(cfgs)),
                        overwrite=args.overwrite)
    if len(cfgs) > 1 and len(states) == len(cfgs) and states[-1].get("finished"):
        name = os.path.splitext(os.path.basename(args.config))[0]
        print(f"all {len(cfgs)} stages done; ship the last with: prgflow publish {cfgs[-1].out_dir} {name}")
    if int(os.environ.get("RANK", "0")) == 0:  # under torchrun every rank gets here; one result is written
        write_json_result(args.json, train_result(args.config, cfgs, states))
    return 0


def train_result(config: str, cfgs: list, states: list[dict]) -> dict:
    """What ``--json`` holds: the run folder, the last stage's final step, best validation error and weights, per stage."""
    stages = [stage_result(k, cfg, state) for k, (cfg, state) in enumerate(zip(cfgs, states), start=1)]
    last = stages[-1]
    return {"config": config, "out_dir": cfgs[0].out_dir, "stages_planned": len(cfgs), "stages_run": len(stages),
            "finished": len(stages) == len(cfgs) and last["finished"], "final_step": last["step"],
            "best_val_px": last["best_val_px"], "best_step": last["best_step"], "best_weights": last["best_weights"],
            "stages": stages}


def stage_result(k: int, cfg, state: dict) -> dict:
    """One stage of the recipe: its folder, final step, best validation E_scale + E_trans (paper px), checkpoints.

    A stage skipped on ``--resume`` (already finished) takes its numbers from its ``last.json``.
    """
    from prgflow.errors import CheckpointError
    from prgflow.training.checkpoint import read_last

    try:
        record = read_last(cfg.out_dir) or {}
    except CheckpointError:  # the numbers of a damaged record are left out, the training's own are kept
        record = {}
    values = {**record, **state} if state.get("skipped") else state
    best = os.path.join(cfg.out_dir, "best.safetensors")
    checkpoint = {key: os.path.join(cfg.out_dir, record[key]) for key in ("weights", "optim", "ema")
                  if isinstance(record.get(key), str)}
    return {"stage": k, "out_dir": cfg.out_dir, "skipped": bool(state.get("skipped")), "step": values.get("step"),
            "finished": bool(values.get("finished")), "stopped_early": bool(values.get("stopped_early")),
            "best_val_px": values.get("best_val"), "best_step": values.get("best_step"),
            "last_val": values.get("last_val"), "best_weights": best if os.path.isfile(best) else None,
            "last_checkpoint": checkpoint or None}
