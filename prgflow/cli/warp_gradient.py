"""``prgflow warp-gradient MODEL``: each block's gradient split by path (own loss, composition, image warp)."""

from __future__ import annotations

import argparse

from prgflow.cli.options import add_json_option, check_outputs, nonneg_float, nonneg_int, positive_int, write_json_result


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "warp-gradient",
        help="split each block's training gradient into its own loss, the composed warp and the image warp",
        description="On training batches, the gradient on each block's weights from its own loss term, from the "
        "later blocks' terms through the composed warp, and from them through the image warps (the path "
        "detach_warps cuts); norms and the cosine of the warp path with the rest.",
    )
    p.add_argument("model", help="shipped model name, run folder or .safetensors (its architecture and weights)")
    p.add_argument("--init", action="store_true", help="the model's architecture at its random initialisation")
    p.add_argument("--seed", type=nonneg_int, default=0, help="seed of --init and of the batches")
    p.add_argument("--batches", type=positive_int, default=4, help="batches to average over")
    p.add_argument("--batch-size", type=positive_int, default=32, help="pairs per batch (default 32)")
    p.add_argument("--gamma", default=None, choices=("gamma1", "gamma2"), help="gamma1 / gamma2 (default: what the model trained on)")
    p.add_argument("--source", default="embedded:train+procedural", help="image source of the batches")
    p.add_argument("--block-loss-weight", type=nonneg_float, default=0.5, help="w_k of the blocks but the last")
    add_json_option(p, "the configuration and the rows")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import torch
    from tqdm import tqdm

    from prgflow.data.pairs import resolve_gamma
    from prgflow.data.stream import StepBatches, StreamConfig
    from prgflow.errors import InputError
    from prgflow.estimator import Estimator
    from prgflow.losses.transforms import network_input
    from prgflow.models import create_model_from_spec
    from prgflow.training.warp_gradient import block_gradients, format_block_gradients

    check_outputs(args, files=("json",))
    est = Estimator.from_pretrained(args.model, device="cpu")
    spec, cfg, name = est.spec, est.meta, est.name
    torch.manual_seed(args.seed)
    model = create_model_from_spec(spec) if args.init else est.model
    if len(model.blocks) < 2 or not model.inverse_compositional:
        raise InputError(f"{name} has no warp between blocks (one block, or not inverse-compositional)")
    gamma = args.gamma or cfg.get("gamma", "gamma1")
    stream = StepBatches(StreamConfig(source=args.source, gamma=resolve_gamma(gamma), da_strength=0.0,
                                      grey=spec.in_channels == 1, batch_size=args.batch_size, seed=args.seed, rank=0))

    def batches():
        for step in tqdm(range(args.batches), desc="warp-gradient", unit="batch"):
            x_u8, target = stream[step]
            yield network_input(x_u8.float().div_(255.0), "I"), target

    rows = block_gradients(model, batches(), args.block_loss_weight)
    what = "random initialisation" if args.init else "trained weights"
    print(f"{name} ({what}), {args.batches} x {args.batch_size} pairs, {gamma}, {args.source}: "
          "L2 norms of the gradient on each block's weights")
    print(format_block_gradients(rows))
    write_json_result(args.json, {"model": name, "init": args.init, "gamma": gamma, "batches": args.batches,
                                  "batch_size": args.batch_size, "source": args.source, "seed": args.seed,
                                  "block_loss_weight": args.block_loss_weight, "rows": [r.as_dict() for r in rows]})
    return 0

