"""``prgflow`` console script: dispatches to one small module per subcommand.

Each subcommand module exposes ``add_parser(subparsers)`` which registers its
parser and sets ``func`` (a callable taking the parsed ``argparse.Namespace``
and returning an exit code).

Start-up stays light: :data:`SUBCOMMANDS` holds each command's module *and* its
one-line help, so ``prgflow --help`` and ``prgflow --version`` import neither
PyTorch nor OpenCV.  A command's module is imported only when that command is
invoked (or its own ``--help`` is asked); a module of ours that cannot be
imported fails loudly, it is never skipped.

What the user sees when a command fails (one line on stderr, never a traceback):

- a :class:`PRGFlowError` (bad input, refused on purpose): ``prgflow CMD: error:
  MESSAGE``, exit 2;
- an ``OSError`` that names a file (permission denied, disk full, ...): the
  same one line naming the path, exit 1;
- anything else: ``prgflow CMD: error: unexpected TypeName: message (full
  report written to PATH)``, exit 1; the report (traceback, versions, command
  line) goes under the user's cache folder (``$XDG_CACHE_HOME/prgflow`` or
  ``~/.cache/prgflow``, else the system temp folder);
- Ctrl-C: ``prgflow CMD: interrupted``, exit 130.

Every command takes ``--json PATH`` (:func:`prgflow.cli.options.add_json_option`); the path is checked
here before the command starts, and with ``--json -`` the command's printed text goes to stderr so
that standard output holds the JSON alone (:func:`prgflow.cli.options.json_output`).

``prgflow -v CMD ...`` also prints the traceback of an unexpected error, for
developers.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import importlib
import logging
import os
import platform
import sys
import tempfile
import traceback
from typing import Sequence

from prgflow.errors import PRGFlowError

# subcommand name -> (module, one-line help); adding a command is one line here plus its module.
# The help is what `prgflow --help` lists without importing the module (tests/test_cli_main.py keeps
# it equal to the help the module registers).
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "fly": ("prgflow.cli.fly", "simulate a flight, run the odometry, print trajectory errors (the paper's Table TrajEval)"),
    "simulate": ("prgflow.cli.simulate", "simulate a flight (camera, IMU, sonar, ground truth) and write it in the EuRoC layout"),
    "odometry": ("prgflow.cli.odometry", "run the odometry pipeline on a EuRoC/ASL folder or a ROS 1/ROS 2 bag"),
    "estimate": ("prgflow.cli.estimate", "estimate s, tx, ty between two images"),
    "models": ("prgflow.cli.models", "list networks with size and FLOPs (or the shipped weights)"),
    "train": ("prgflow.cli.train", "train a network from a YAML config"),
    "publish": ("prgflow.cli.publish", "turn a finished training run into a shipped model"),
    "eval": ("prgflow.cli.evaluate", "evaluate a network (or a classical baseline) on the frozen test sets"),
    "bench": ("prgflow.cli.bench", "benchmarks: classical baselines, pair stream, speed, confidence, profile, accuracy, ..."),
    "export": ("prgflow.cli.export", "export a network to ONNX / int8 ONNX / TFLite, with parity and accuracy checks"),
    "recommend": ("prgflow.cli.recommend", "pick the network/board for a quadrotor: error <= 2.5 px, then maximum FPS"),
    "experiments": ("prgflow.cli.experiments", "reproduce a paper table (DiffWarping, DiffArchLarge, ..., AccCombined)"),
    "stream": ("prgflow.cli.stream", "send the odometry's flow to an autopilot as MAVLink OPTICAL_FLOW_RAD (like a PX4Flow board)"),
    "warp-gradient": ("prgflow.cli.warp_gradient",
                      "split each block's training gradient into its own loss, the composed warp and the image warp"),
    "report": ("prgflow.cli.report", "regenerate the committed result files from their commands (resumable, --quick), or --check they are current"),
}

EXIT_USAGE, EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_BROKEN_PIPE = 2, 1, 130, 141


def package_version() -> str:
    """The installed distribution's version, else :data:`prgflow.__version__` (a source checkout)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("prgflow")
    except PackageNotFoundError:
        from prgflow import __version__

        return __version__


class _VersionAction(argparse.Action):
    """``--version``: like argparse's own, but the version is only looked up when asked for."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS, **kwargs) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        print(f"prgflow {package_version()}")
        parser.exit(0)


def command_of(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv``: its first word that is not an option (top-level options take no value)."""
    for word in argv:
        if word == "--":
            return None
        if not word.startswith("-"):
            return word
    return None


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The top-level parser; only ``command``'s module (if any) is imported and registers its full parser."""
    parser = argparse.ArgumentParser(
        prog="prgflow", description="PRGFlow: deep, SWAP-aware visual-inertial odometry for small drones."
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log more; show the traceback of an unexpected error")
    parser.add_argument("--version", action=_VersionAction, help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_line) in SUBCOMMANDS.items():
        if name == command:
            importlib.import_module(module).add_parser(sub)
        else:  # listed for --help and for argparse's "invalid choice" message, never parsed
            sub.add_parser(name, help=help_line, add_help=False)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``prgflow ARGV``; the exit status is returned (argparse's usage errors included), never raised."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = command_of(argv)
    top_level = argv[: argv.index(command)] if command is not None else argv
    verbose = "-v" in top_level or "--verbose" in top_level
    try:
        with guarded_stdout():
            parser = build_parser(command if command in SUBCOMMANDS else None)
            args = parser.parse_args(argv)
            if getattr(args, "benchmark", None):  # `prgflow bench speed: error: ...` names the sub-benchmark too
                command = f"{command} {args.benchmark}"
            logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                                format="%(levelname)s %(message)s")
            if not getattr(args, "func", None):
                parser.print_usage(sys.stderr)
                print(f"prgflow: error: give a COMMAND, one of: {', '.join(SUBCOMMANDS)} "
                      "(prgflow --help says what each does)", file=sys.stderr)
                return EXIT_USAGE
            from prgflow.cli.options import json_output

            with json_output(args):  # --json checked before the command; with --json -, its printed text goes to stderr
                return int(args.func(args) or 0)
    except SystemExit as done:  # argparse's --help / --version / usage error (already printed), or a command's exit
        return exit_status(done)
    except BaseException as err:  # noqa: BLE001 - every other failure becomes one line
        return report_failure(err, command or "", argv, verbose)


def exit_status(done: SystemExit) -> int:
    """The status a ``SystemExit`` stands for (``None``: 0; a message: printed, 1), as the interpreter would exit."""
    if done.code is None or isinstance(done.code, int):
        return int(done.code or 0)
    print(done.code, file=sys.stderr)
    return EXIT_FAILURE


def report_failure(err: BaseException, command: str, argv: Sequence[str], verbose: bool = False) -> int:
    """Print ``err`` as one line on stderr and return the exit status (see the module docstring)."""
    prefix = f"prgflow {command}".rstrip() + ": "
    if isinstance(err, KeyboardInterrupt):
        print(prefix + "interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    if isinstance(err, BrokenPipeError):  # `prgflow models | head`: the reader left; not an error of ours
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    if verbose and not isinstance(err, PRGFlowError):
        traceback.print_exception(type(err), err, err.__traceback__, file=sys.stderr)
    if isinstance(err, PRGFlowError):
        print(prefix + "error: " + one_line(str(err)), file=sys.stderr)
        return EXIT_USAGE
    if isinstance(err, OSError) and err.filename is not None:
        print(prefix + "error: " + os_error_line(err), file=sys.stderr)
        return EXIT_FAILURE
    if isinstance(err, StdoutWriteError):  # `prgflow estimate ... > /proc/version`
        _silence_stdout()
        print(prefix + f"error: cannot write to standard output ({err.strerror or 'I/O error'}); "
              "redirect it to a writable file or use --json PATH", file=sys.stderr)
        return EXIT_FAILURE
    if isinstance(err, ModuleNotFoundError) and err.name and err.name.split(".")[0] in _optional_packages():
        from prgflow.optional import missing_message

        print(prefix + "error: " + missing_message(err.name, f"prgflow {command}".rstrip()), file=sys.stderr)
        return EXIT_FAILURE
    report = write_crash_report(err, argv)
    where = f"full report written to {report}" if report else "no report could be written; rerun with -v to see the traceback"
    text = one_line(str(err))
    print(prefix + f"error: unexpected {type(err).__name__}" + (f": {text}" if text else "") + f" ({where})", file=sys.stderr)
    return EXIT_FAILURE


class StdoutWriteError(OSError):
    """Standard output could not be written (a full disk, a device that refuses writes)."""


class _GuardedStream:
    """Standard output whose write errors are told apart from the command's own file errors."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text: str) -> int:
        return self._guarded(self._stream.write, text)

    def flush(self) -> None:
        self._guarded(self._stream.flush)

    @staticmethod
    def _guarded(call, *args):
        try:
            return call(*args)
        except BrokenPipeError:  # the reader left: handled apart (exit 141, quietly)
            raise
        except OSError as err:
            raise StdoutWriteError(err.errno, err.strerror) from None

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


@contextlib.contextmanager
def guarded_stdout():
    """Run the body with ``sys.stdout`` wrapped so that a failed print raises :class:`StdoutWriteError`."""
    original = sys.stdout
    sys.stdout = _GuardedStream(original)
    try:
        yield
    finally:
        try:
            sys.stdout.flush()  # what the body printed last is written now, inside the guard
        finally:
            sys.stdout = original


def _optional_packages() -> set[str]:
    """Top-level names of the optional third-party packages (a missing one is an install step, not a bug)."""
    from prgflow.optional import EXTRAS

    return set(EXTRAS)


def one_line(text: str, limit: int = 400) -> str:
    """``text`` with its lines joined and cut to ``limit`` characters (the CLI prints one line)."""
    flat = " ".join(part.strip() for part in text.splitlines() if part.strip())
    return flat if len(flat) <= limit else flat[: limit - 3] + "..."


def os_error_line(err: OSError) -> str:
    """``Permission denied: out/rows.json (check the path, ...)``: the operating system's reason and the file."""
    path = f"{err.filename} -> {err.filename2}" if err.filename2 is not None else str(err.filename)
    reason = err.strerror or type(err).__name__
    return f"{reason}: {path} (check the path, the folder's permissions and the free disk space)"


def report_dirs() -> list[str]:
    """Where crash reports go, in order of preference."""
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    cache = xdg if os.path.isabs(xdg) else os.path.join(os.path.expanduser("~"), ".cache")
    return [os.path.join(cache, "prgflow"), os.path.join(tempfile.gettempdir(), "prgflow")]


def write_crash_report(err: BaseException, argv: Sequence[str]) -> str | None:
    """Write the traceback and context of ``err`` to a new file; its path, or None. Never raises."""
    try:
        stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
        text = "\n".join([
            f"prgflow crash report, {datetime.datetime.now().isoformat(timespec='seconds')}",
            f"command: prgflow {' '.join(argv)}",
            f"prgflow {package_version()}, Python {platform.python_version()}, {platform.platform()}",
            "",
            "".join(traceback.format_exception(type(err), err, err.__traceback__)),
        ])
    except BaseException:  # noqa: BLE001 - the report must not fail the report
        return None
    for folder in report_dirs():
        try:
            os.makedirs(folder, exist_ok=True)
            fd, path = tempfile.mkstemp(prefix=f"crash-{stamp}-", suffix=".txt", dir=folder)
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(text)
            return path
        except Exception:  # noqa: BLE001 - an unwritable folder: try the next one
            continue
    return None


def _silence_stdout() -> None:
    """After a broken pipe, point stdout at /dev/null so the interpreter's final flush does not fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # io.UnsupportedOperation: a stream with no file (tests)
        pass


if __name__ == "__main__":
    sys.exit(main())
