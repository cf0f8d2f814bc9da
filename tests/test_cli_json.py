"""``--json PATH`` on every subcommand: one option, strict JSON to a file, or with ``-`` alone on standard output.

Each case runs a command at its smallest size twice: with ``--json -`` (standard output must hold the JSON
and nothing else; the printed text goes to stderr) and with ``--json PATH`` (the file must hold the same
document; the printed text stays on stdout).  A path under a regular file is refused in one line before
the command writes anything.  Every subcommand the parser knows (``bench``'s included) must have the
shared option and a case here, so a new command without ``--json`` fails.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import cv2
import numpy as np
import pytest
import yaml

from prgflow.cli.main import SUBCOMMANDS, build_parser, main

TINY_NET = "vanilla:small:PSx1"  # a random one-block network: the fastest to build and export
MAV = ("--mavlink", "udpout:127.0.0.1:9")  # UDP to the discard port: sending never blocks nor fails
TRAIN = dict(
    arch="vanilla", size="small", warps="PSx1", source="procedural:4", val_source="procedural:4", val_pairs=4,
    batch_size=2, lr=0.001, steps_per_epoch=4, max_steps=4, checkpoint_every=2, log_every=2,
    threads=1, tensorboard=False, seed=3, out_dir="run",
)
SPEED_ROW = dict(kind="deep", model="vanilla4-t2s2-small", runtime="torch", isa="native", threads=1, batch=1,
                 pairs_per_s=1234.5, latency_ms=0.81, latency_p10_ms=0.8, latency_p90_ms=0.9)


# ---------------------------------------------------------------- helpers
def cli(argv: Sequence[str]) -> tuple[int, str, str]:
    """``prgflow ARGV`` in this process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


def strict_loads(text: str) -> object:
    """JSON as a strict reader takes it: NaN / Infinity refused."""
    def refuse(word: str) -> None:
        raise AssertionError(f"non-standard JSON constant {word}")

    return json.loads(text, parse_constant=refuse)


def same_shape(a: object, b: object, where: str = "$") -> None:
    """Same keys, list lengths and leaf types (for documents holding timings, which differ run to run)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), f"{where}: keys {list(a)} != {list(b) if isinstance(b, dict) else b}"
        for k in a:
            same_shape(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{where}: {len(a)} items != {b}"
        for i, (x, y) in enumerate(zip(a, b)):
            same_shape(x, y, f"{where}[{i}]")
    elif a is not None and b is not None:  # a timing may be null (not finite) in one run only
        numbers = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (a, b))
        assert numbers or type(a) is type(b), f"{where}: {a!r} vs {b!r}"


def without(doc: object, keys: tuple[str, ...]) -> object:
    """``doc`` with the entries named ``keys`` removed at every depth."""
    if isinstance(doc, dict):
        return {k: without(v, keys) for k, v in doc.items() if k not in keys}
    if isinstance(doc, list):
        return [without(v, keys) for v in doc]
    return doc


def texture(size: int = 200) -> np.ndarray:
    rng = np.random.default_rng(5)
    small = rng.uniform(0, 255, (size // 8, size // 8)).astype(np.float32)
    return np.clip(cv2.resize(small, (size, size), interpolation=cv2.INTER_CUBIC), 0, 255).astype(np.uint8)


# ---------------------------------------------------------------- shared inputs (built once)
@pytest.fixture(scope="module")
def flight_dir(tmp_path_factory) -> str:
    """A one-second simulated flight in the EuRoC layout."""
    from prgflow.simulation import simulate_flight, write_euroc

    root = tmp_path_factory.mktemp("flight")
    write_euroc(simulate_flight("line", seed=0, duration=1.0), str(root))
    return str(root)


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory) -> str:
    """A finished four-step training run."""
    from prgflow.training import TrainConfig, train

    out = str(tmp_path_factory.mktemp("trained") / "run")
    train(TrainConfig(**{**TRAIN, "out_dir": out}), progress=False)
    return out


# ---------------------------------------------------------------- the cases
@dataclass(frozen=True)
class Case:
    """``argv`` (without ``--json``) of one command, built in the case's folder by ``setup(tmp, request)``."""

    id: str
    setup: Callable[[Path, pytest.FixtureRequest], Sequence[str]]
    printed: str  # a piece of the command's printed text (stderr with --json -, stdout with --json PATH)
    check: Callable[[object], None]
    exact: bool = True  # False: the document holds timings; the two runs must agree in shape only
    timings: tuple[str, ...] = ()  # with exact: keys (at any depth) of timings, left out of the comparison
    rc: int = 0
    command: str = field(default="")

    @property
    def name(self) -> str:
        """The subcommand (``bench classical``) this case covers."""
        return self.command or self.id


def argv(*words: str) -> Callable[[Path, pytest.FixtureRequest], Sequence[str]]:
    return lambda tmp, request: words


def _estimate(tmp: Path, request) -> Sequence[str]:
    cv2.imwrite(str(tmp / "a.png"), texture())
    return ("estimate", "a.png", "a.png", "--device", "cpu")


def _speed_json(tmp: Path, request) -> Sequence[str]:
    (tmp / "speed.json").write_text(json.dumps({"machine": "test machine", "rows": [SPEED_ROW]}))
    return ("bench", "speed", "--from-json", "speed.json")


def _odometry(tmp: Path, request) -> Sequence[str]:
    return ("odometry", request.getfixturevalue("flight_dir"), "--estimator", "oracle")


def _train(tmp: Path, request) -> Sequence[str]:
    (tmp / "c.yaml").write_text(yaml.safe_dump(TRAIN))
    return ("train", "c.yaml", "--no-progress", "--overwrite")  # the second run starts over in the first one's folder


def _publish(tmp: Path, request) -> Sequence[str]:
    shutil.copytree(request.getfixturevalue("trained_run"), tmp / "run")
    return ("publish", "run", "m", "--package-root", "pkg", "--docs-root", "docs", "--n", "4")


def has(*keys: str) -> Callable[[object], None]:
    def check(doc: object) -> None:
        assert isinstance(doc, dict) and set(keys) <= set(doc), f"missing {set(keys) - set(doc or {})} in {doc}"
    return check


def rows_with(*keys: str) -> Callable[[object], None]:
    def check(doc: object) -> None:
        assert isinstance(doc, list) and doc and all(set(keys) <= set(r) for r in doc), doc
    return check


def check_train(doc) -> None:
    has("out_dir", "final_step", "best_val_px", "best_weights", "stages")(doc)
    assert doc["final_step"] == TRAIN["max_steps"] and doc["finished"] and doc["best_weights"] == os.path.join("run", "best.safetensors")
    (stage,) = doc["stages"]
    assert stage["last_checkpoint"]["weights"] == os.path.join("run", f"ckpt-{TRAIN['max_steps']:08d}.safetensors")
    assert os.path.isfile(stage["last_checkpoint"]["weights"]) and stage["best_val_px"] > 0


def check_publish(doc) -> None:
    has("model_dir", "docs_dir", "files", "eval")(doc)
    assert doc["model_dir"] == os.path.join("pkg", "m") and os.path.join("pkg", "m", "model.safetensors") in doc["files"]
    assert doc["eval"] == strict_loads(Path("pkg/m/eval.json").read_text())  # the numbers the model ships with


def check_simulate(doc) -> None:
    has("out", "duration_s", "length_m", "files", "frames")(doc)
    assert doc["duration_s"] == pytest.approx(1.0) and doc["frames"] == len(os.listdir(doc["frames_dir"]))
    assert all(os.path.isfile(f) for f in doc["files"]) and os.path.join("sim", "mav0", "imu0", "data.csv") in doc["files"]


def check_stream(doc) -> None:
    has("sent", "pairs", "wall_s")(doc)
    assert doc["sent"]["optical_flow_rad"] == doc["pairs"] >= 5 and doc["sent"]["heartbeat"] >= 1


def check_recommend(doc) -> None:
    has("budget", "best", "candidates")(doc)
    assert doc["best"]["model"] == "m1" and [c["model"] for c in doc["candidates"]] == ["m1", "m2"]
    assert doc["candidates"][1]["rejected"] == ["error 3.00 px > 2.5 px"]


def check_export(doc) -> None:
    has("files", "parity_max_abs", "opset")(doc)
    assert doc["files"] == ["m.onnx"] and os.path.isfile("m.onnx") and doc["parity_max_abs"] < 1e-4


def check_experiments(doc) -> None:
    (table,) = doc["tables"]
    assert table["table"] == "TradMethods" and table["rows"][0]["row"] == "Identity"
    assert table["rows"][0]["e_scale/gamma1 paper"] == 11.4  # the paper's number, as the CSV holds it


CASES = [
    Case("models", argv("models", "--pattern", "vanilla4-t2s2-small-half"), "FLOPs", rows_with("name", "params", "gflops")),
    Case("estimate", _estimate, "confidence", has("s", "tx", "ty", "confidence")),
    Case("eval", argv("eval", "identity", "--n", "3", "--sets", "gamma1-clean"), "identity", rows_with("model", "set", "e_scale"),
         timings=("ms_per_pair", "ms_wall_per_pair")),
    Case("bench classical", argv("bench", "classical", "--n", "2", "--methods", "identity", "--gammas", "gamma1"),
         "Classical baselines", rows_with("method", "gamma", "e_scale"), exact=False),
    Case("bench pairs", argv("bench", "pairs", "--seconds", "0.01", "--batch-size", "1", "--source", "embedded:test"),
         "pairs/s", rows_with("grey", "da", "pairs_per_s"), exact=False),
    Case("bench speed", argv("bench", "speed", "--models", TINY_NET, "--runtimes", "torch", "--threads", "1", "--batches", "1",
                             "--repeats", "1", "--round-s", "0.01", "--baselines", ""), "machine:", has("machine", "rows"), exact=False),
    Case("bench-speed-from-json", _speed_json, "test machine", has("machine", "rows"), command="bench speed"),
    Case("bench confidence", argv("bench", "confidence", "--estimators", "fft", "--n", "2"), "calibration",
         has("calibration", "tests"), exact=False),
    Case("bench profile", argv("bench", "profile", TINY_NET, "--runs", "1"), "Machine", has("model", "profiles"), exact=False),
    Case("bench accuracy", argv("bench", "accuracy", TINY_NET, "--runtimes", "ort-fp32", "--pairs", "2", "--sets", "gamma1-clean"),
         "random weights", has("model", "rows")),
    Case("bench robustness", argv("bench", "robustness", "--n", "2", "--baselines", "identity", "--sets", "gamma1-clean"),
         "Robustness benchmark", has("config", "rows", "curves"), exact=False),
    Case("fly", argv("fly", "--trajectory", "line", "--duration", "1", "--estimator", "oracle", "--no-plot", "--out", "fly"),
         "TUM files", has("config", "rows"), exact=False),
    Case("simulate", argv("simulate", "--duration", "1", "--out", "sim", "--overwrite"), "ground-truth samples", check_simulate),
    Case("odometry", _odometry, "poses from", has("log", "frames", "poses", "errors_posyaw"), exact=False),
    Case("stream", argv("stream", *MAV, "--estimator", "oracle", "--rate", "max", "--duration", "0.5"), "OPTICAL_FLOW_RAD",
         check_stream, exact=False),
    Case("warp-gradient", argv("warp-gradient", "resnet4-t2s2-small", "--init", "--batches", "1", "--batch-size", "2",
                               "--source", "procedural:4"), "L2 norms", has("model", "rows")),
    Case("export", argv("export", TINY_NET, "--out", "m.onnx"), "parity vs PyTorch", check_export),
    Case("recommend", argv("recommend", "--weight", "100", "--volume", "100", "--power", "10", "--board-spec",
                           "tiny:weight=10,volume=10,power=1", "--fps", "tiny:m1=10", "--fps", "tiny:m2=20",
                           "--error", "m1=1", "--error", "m2=3"), "best:", check_recommend),
    Case("experiments", argv("experiments", "TradMethods", "--no-train", "--eval-pairs", "2", "--runs-dir", "runs", "--out", "res"),
         "TradMethods.csv", check_experiments),
    Case("experiments-list", argv("experiments", "list"), "DiffWarping", has("tables"), command="experiments"),
    Case("train", _train, "stopped at step", check_train, exact=False),
    Case("publish", _publish, "gamma1-clean", check_publish, timings=("ms_per_pair",)),
    Case("report", argv("report", "--list"), " entries: ", has("entries")),
]


def all_commands() -> list[str]:
    """Every subcommand of the parser, each ``bench`` benchmark on its own (``bench classical``)."""
    names = []
    for name in SUBCOMMANDS:
        sub = _subparser(build_parser(name), name)
        benchmarks = [a for a in sub._actions if isinstance(a, argparse._SubParsersAction)]
        names += [f"{name} {b}" for b in benchmarks[0].choices] if benchmarks else [name]
    return names


def _subparser(parser: argparse.ArgumentParser, name: str) -> argparse.ArgumentParser:
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return action.choices[name]


def parser_of(command: str) -> argparse.ArgumentParser:
    words = command.split()
    p = _subparser(build_parser(words[0]), words[0])
    return _subparser(p, words[1]) if len(words) > 1 else p


# ---------------------------------------------------------------- tests
@pytest.mark.parametrize("command", all_commands())
def test_every_subcommand_has_the_shared_json_option(command):
    (opt,) = [a for a in parser_of(command)._actions if "--json" in a.option_strings]
    assert opt.nargs == "?" and opt.const == "-" and opt.default is None and opt.metavar == "PATH"
    assert " as JSON to PATH (- or no PATH: standard output" in opt.help, opt.help  # add_json_option's text


def test_every_subcommand_has_a_case_here():
    assert set(all_commands()) <= {c.name for c in CASES}


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_json_on_stdout_alone_and_the_same_in_a_file(case, tmp_path, monkeypatch, request):
    monkeypatch.chdir(tmp_path)
    args = case.setup(tmp_path, request)
    rc, out, err = cli([*args, "--json", "-"])
    assert rc == case.rc, err
    doc = strict_loads(out)  # stdout is the JSON and nothing else ...
    assert case.printed in err  # ... and the printed text went to stderr
    case.check(doc)
    rc, out, err = cli([*args, "--json", "result.json"])
    assert rc == case.rc, err
    assert case.printed in out and not out.lstrip().startswith(("{", "["))  # the printed text, not the JSON
    in_file = strict_loads((tmp_path / "result.json").read_text())
    if case.exact:
        assert without(in_file, case.timings) == without(doc, case.timings)
    else:
        same_shape(doc, in_file)


@pytest.mark.parametrize("case", [c for c in CASES if c.id != "experiments-list"], ids=lambda c: c.id)
def test_unwritable_json_path_is_one_line_before_any_work(case, tmp_path, monkeypatch, request):
    monkeypatch.chdir(tmp_path)
    args = case.setup(tmp_path, request)
    (tmp_path / "f").write_text("a regular file\n")
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    rc, out, err = cli([*args, "--json", "f/x.json"])
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and out == ""
    assert lines == [f"prgflow {case.name}: error: --json f/x.json: {tmp_path / 'f'} is a file, so the folder cannot be made; "
                     "choose another path"], err
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before  # nothing was written


def test_bare_json_is_standard_output(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, _err = cli(["models", "--pattern", "vanilla4-t2s2-small-half", "--json"])
    rc2, out2, _ = cli(["models", "--pattern", "vanilla4-t2s2-small-half", "--json", "-"])
    assert rc == rc2 == 0 and out == out2 and strict_loads(out)[0]["name"] == "vanilla4-t2s2-small-half"


def test_a_failing_command_with_json_to_stdout_prints_only_its_error_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = cli(["models", "--pattern", "zzz*", "--json", "-"])
    assert rc == 2 and out == ""
    assert err.strip() == "prgflow models: error: --pattern 'zzz*' matches no registered network; prgflow models lists them"


def test_empty_json_path_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = cli(["models", "--json", ""])
    assert rc == 2 and err.strip() == "prgflow models: error: --json: empty path; give a file name"


def test_recommend_without_a_winner_still_writes_its_table(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, _err = cli(["recommend", "--weight", "1", "--board-spec", "big:weight=10,volume=10,power=1", "--fps", "big:m=10",
                         "--error", "m=1", "--json", "-"])
    doc = strict_loads(out)
    assert rc == 1 and doc["best"] is None and doc["candidates"][0]["rejected"] == ["weight 10 g > 1 g"]


def test_estimate_json_over_an_input_image_is_refused(tmp_path, monkeypatch):
    """``--json`` was a bare flag of estimate: ``estimate --json a.png b.png c.png`` must not write over a.png."""
    monkeypatch.chdir(tmp_path)
    for name in ("a.png", "b.png"):
        cv2.imwrite(name, texture())
    before = Path("a.png").read_bytes()
    rc, _out, err = cli(["estimate", "--json", "a.png", "a.png", "b.png"])
    assert rc == 2 and "--json a.png: is one of the input images" in err
    assert Path("a.png").read_bytes() == before


def test_write_json_result_writes_the_same_text_to_stdout_and_to_a_file(tmp_path, capsys):
    from prgflow.cli.options import write_json_result

    doc = {"a": [1, 2.5, float("nan")], "b": np.float32(0.5), "c": float("inf")}
    write_json_result("-", doc)
    write_json_result(str(tmp_path / "d.json"), doc)
    write_json_result(None, doc)  # --json not given: nothing
    assert capsys.readouterr().out == (tmp_path / "d.json").read_text()
    assert strict_loads((tmp_path / "d.json").read_text()) == {"a": [1, 2.5, None], "b": 0.5, "c": None}


def test_a_disk_error_while_writing_the_json_is_one_line_naming_the_file(tmp_path):
    from unittest import mock

    target = str(tmp_path / "rows.json")
    with mock.patch("prgflow.cli.options.write_json_atomic", side_effect=OSError(28, "No space left on device", target)):
        rc, _out, err = cli(["models", "--pattern", "vanilla4-t2s2-small-half", "--json", target])
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 1 and len(lines) == 1
    assert lines[0].startswith(f"prgflow models: error: No space left on device: {target} (check the path"), err
