"""``prgflow train CONFIG.yaml``: train a network (``--resume`` continues exactly).

Several GPUs or machines: ``torchrun --nproc-per-node N -m prgflow.cli.main train CONFIG.yaml``
(PyTorch DistributedDataParallel; gloo on CPU, nccl on CUDA).
"""

from __future__ import annotations

import argparse

import yaml


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train a network from a YAML config", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("config", help="YAML file of prgflow.training.TrainConfig options")
    p.add_argument("--resume", action="store_true", help="continue from the last checkpoint in out_dir")
    p.add_argument("--out-dir", help="override out_dir")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any option, e.g. --set lr=3e-4 --set max_steps=2000 (YAML values)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)


def parse_overrides(items: list[str]) -> dict:
    from prgflow.errors import ConfigError

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--set needs KEY=VALUE, got {item!r}")
        out[key.strip()] = yaml.safe_load(value)
    return out


def run(args: argparse.Namespace) -> int:
    from prgflow.training import load_config, train

    overrides = parse_overrides(args.set)
    if args.out_dir:
        overrides["out_dir"] = args.out_dir
    cfg = load_config(args.config, overrides)
    state = train(cfg, resume=args.resume, progress=not args.no_progress)
    print(f"stopped at step {state['step']} ({'finished' if state['finished'] else 'budget reached; --resume continues'}); "
          f"best validation E_scale+E_trans {state['best_val']:.2f} px at step {state['best_step']}; out: {cfg.out_dir}")
    return 0
