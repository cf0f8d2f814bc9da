"""``prgflow`` console script: dispatches to one small module per subcommand.

Each subcommand module exposes ``add_parser(subparsers)`` which registers its
parser and sets ``func`` (a callable taking the parsed ``argparse.Namespace``
and returning an exit code).  Errors of the package (``PRGFlowError``) are
printed as one clear line, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from prgflow.errors import PRGFlowError

# subcommand name -> module (kept as data: adding a command is one line)
SUBCOMMANDS: dict[str, str] = {
    "fly": "prgflow.cli.fly",
    "simulate": "prgflow.cli.simulate",
    "odometry": "prgflow.cli.odometry",
    "estimate": "prgflow.cli.estimate",
    "models": "prgflow.cli.models",
    "train": "prgflow.cli.train",
    "publish": "prgflow.cli.publish",
    "eval": "prgflow.cli.evaluate",
    "bench": "prgflow.cli.bench",
    "export": "prgflow.cli.export",
    "recommend": "prgflow.cli.recommend",
    "experiments": "prgflow.cli.experiments",
    "stream": "prgflow.cli.stream",
    "warp-gradient": "prgflow.cli.warp_gradient",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="prgflow", description="PRGFlow: deep, SWAP-aware visual-inertial odometry for small drones."
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log more")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module in SUBCOMMANDS.items():
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as err:
            if err.name == module:  # subcommand not implemented in this build
                continue
            raise
        mod.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except PRGFlowError as err:
        print(f"prgflow {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"prgflow {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
