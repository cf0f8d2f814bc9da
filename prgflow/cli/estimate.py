"""``prgflow estimate IMG1 IMG2``: the pseudo-similarity between two images."""

from __future__ import annotations

import argparse
import os

from prgflow.cli.options import STDOUT, add_json_option, write_json_result
from prgflow.errors import InputError
from prgflow.estimation_images import FIT_MODES, estimate_images
from prgflow.estimators.registry import DEFAULT_ESTIMATOR, DEFAULT_NETWORK


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "estimate",
        help="estimate s, tx, ty between two images",
        description="Estimate the pseudo-similarity (zoom s, shift tx, ty) that maps IMG1 onto IMG2. "
        "Images larger than 128 x 128 are reduced to the network's patch: --fit crop takes the centre "
        "128 x 128 (default), --fit resize shrinks the centre square to 128 x 128. Accepted: grey, RGB or RGBA "
        "files of 8 or 16 bits, or float in [0, 1] (NaN, inf or values outside [0, 1] are refused); "
        "both images the same size.",
    )
    p.add_argument("image1")
    p.add_argument("image2")
    p.add_argument("--model", default=None,
                   help=f"estimator name (default {DEFAULT_ESTIMATOR}, the shipped network from its ONNX graph, refined; "
                        f"with --no-refine the cascade {DEFAULT_NETWORK}; NAME+lk is refined, a shipped name alone is "
                        "the PyTorch network; a run folder, .safetensors or a classical baseline work too)")
    p.add_argument("--fit", choices=FIT_MODES, default="crop")
    p.add_argument("--device", default=None,
                   help="cpu, cuda, cuda:N or mps: run the PyTorch network there (default: the shipped graph on the CPU)")
    p.add_argument("--refine", action=argparse.BooleanOptionalAction, default=True,
                   help="polish the network's estimate with Lucas-Kanade and a global ZNCC search (the default "
                        "estimator, docs/refinement.md); --no-refine gives the networks alone (a named --model "
                        "as given)")
    p.add_argument("--presmooth", action=argparse.BooleanOptionalAction, default=True,
                   help="let the network blur a noisy pair a little first, by the pair's measured noise (the "
                        "default, docs/robustness.md); --no-presmooth feeds it the patches as given")
    add_json_option(p, "the estimate (s, tx, ty, their pixels, confidence, model)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    _check_json_is_no_image(args)
    res = estimate_images(args.image1, args.image2, model=args.model, fit=args.fit, device=args.device, refine=args.refine,
                          presmooth=args.presmooth)
    print(f"model {res['model']}  (fit: {res['fit']}, patch from {res['patch_source_px']} px)")
    print(f"  s  = {res['s']:+.5f}   zoom x{1 + res['s']:.4f}")
    print(f"  tx = {res['tx']:+.5f}   {res['tx_px']:+.2f} px (image 1 content moved right)")
    print(f"  ty = {res['ty']:+.5f}   {res['ty_px']:+.2f} px (moved down)")
    print(f"  confidence {res['confidence']:.2f}  (calibrated P(error <= 2 paper px), lowered when the patches "
          "lack the texture to confirm it; below 0.5 = do not trust)")
    write_json_result(args.json, res)
    return 0


def _check_json_is_no_image(args: argparse.Namespace) -> None:
    """``--json`` once was a bare flag: ``estimate --json a.png b.png c.png`` must not write over ``a.png``."""
    if not args.json or args.json == STDOUT:
        return
    for image in (args.image1, args.image2):
        if image and os.path.exists(image) and os.path.exists(args.json) and os.path.samefile(image, args.json):
            raise InputError(f"--json {args.json}: is one of the input images; give the JSON its own file (or --json - "
                             "for standard output)")
