"""Hostile cases for the command line as a whole: top level, bench, export, stream, eval, experiments, models,
recommend and warp-gradient.

Every error must fire before any work (so each case is fast); the "ok" cases run
at tiny sizes and check the result against a known truth (the frozen sets' own
labels, the package metadata, the CSV's own timing).  API-style cases call
``main([...])`` with one function patched to fail, to pin down how the CLI
reports an unexpected exception, a disk error, Ctrl-C and a missing optional
package.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Callable, Sequence
from unittest import mock

import numpy as np

from hostile.harness import Case, Outcome

MAV = ("--mavlink", "udpout:127.0.0.1:9")  # UDP to the discard port: sending never blocks nor fails
TINY = "vanilla:small:PSx1"  # a random one-block network: the fastest to build and export


# ---------------------------------------------------------------- setups
def a_file(tmp: Path) -> None:
    """``f``: a regular file, so ``f/x.json`` can never be written (whoever runs the tests, root included)."""
    (tmp / "f").write_text("I am a file\n")


def junk_onnx(tmp: Path) -> None:
    (tmp / "old.onnx").write_bytes(b"an older export the user keeps\n")


def weights(tmp: Path) -> None:
    (tmp / "model.safetensors").write_bytes(b"\x08\x00\x00\x00\x00\x00\x00\x00{}      ")


def speed_json(rows: object) -> Callable[[Path], None]:
    def setup(tmp: Path) -> None:
        doc = {"machine": "test machine", "rows": rows} if rows is not None else {"machine": "m"}
        (tmp / "speed.json").write_text(json.dumps(doc))

    return setup


def text_file(name: str, text: str) -> Callable[[Path], None]:
    def setup(tmp: Path) -> None:
        (tmp / name).write_text(text)

    return setup


GOOD_ROW = dict(kind="deep", model="vanilla4-t2s2-small", runtime="torch", isa="native", threads=1, batch=1,
                pairs_per_s=1234.5, latency_ms=0.81, latency_p10_ms=0.8, latency_p90_ms=0.9)


# ---------------------------------------------------------------- checks
def strict_json(path: str) -> object:
    """The file parsed by a reader that refuses NaN / Infinity (what strict JSON means)."""
    def refuse(word: str) -> None:
        raise AssertionError(f"{path}: non-standard JSON constant {word}")

    return json.loads(Path(path).read_text(), parse_constant=refuse)


def frozen_identity_errors(set_name: str, n: int) -> tuple[float, float]:
    """The identity predictor's E_scale / E_trans from the frozen set's own labels (PROTOCOL.md's formulas)."""
    from prgflow.data import frozen_set

    labels = frozen_set(set_name, n=n, source="embedded:test").labels  # [n, 3] = s, tx, ty
    return float(np.median(np.abs(labels[:, 0]) * math.hypot(64, 64))), float(np.median(64 * np.hypot(labels[:, 1], labels[:, 2])))


def check_version(tmp: Path, out: Outcome) -> None:
    from importlib.metadata import version

    assert out.stdout.strip() == f"prgflow {version('prgflow')}", out.stdout


def check_help(tmp: Path, out: Outcome) -> None:
    from prgflow.cli.main import SUBCOMMANDS

    for name, (_module, help_line) in SUBCOMMANDS.items():
        assert re.search(rf"^\s+{re.escape(name)}\b", out.stdout, re.M), f"{name} missing from --help"
        assert help_line.split()[0] in out.stdout


def check_eval_identity(tmp: Path, out: Outcome) -> None:
    (row,) = strict_json(str(tmp / "e.json"))
    e_scale, e_trans = frozen_identity_errors("gamma1-clean", 3)
    assert row["model"] == "identity" and row["set"] == "gamma1-clean" and row["n"] == 3
    assert math.isclose(row["e_scale"], e_scale, rel_tol=1e-9) and math.isclose(row["e_trans"], e_trans, rel_tol=1e-9)


def check_classical_identity(tmp: Path, out: Outcome) -> None:
    rows = strict_json(str(tmp / "c.json"))
    e_scale, e_trans = frozen_identity_errors("gamma1-clean", 2)
    clean = [r for r in rows if r["method"] == "identity" and r["gamma"] == "gamma1" and not r["da"]]
    assert len(clean) == 1, rows
    assert math.isclose(clean[0]["e_scale"], e_scale, rel_tol=1e-9) and math.isclose(clean[0]["e_trans"], e_trans, rel_tol=1e-9)
    assert (tmp / "c.md").read_text().startswith("## Classical baselines")


def check_models_json(tmp: Path, out: Outcome) -> None:
    (row,) = strict_json(str(tmp / "f"))  # the old file was replaced, atomically, by the listing
    assert row["name"] == "vanilla4-t2s2-small-half" and row["size"] == "small"
    assert row["mb"] <= 0.83 and math.isclose(row["mb"], row["params"] * 4 / 1e6, abs_tol=1e-4)  # float32 weights


def check_from_json(tmp: Path, out: Outcome) -> None:
    md = (tmp / "s.md").read_text()
    assert "Machine: test machine" in md and "| vanilla4-t2s2-small | torch | native | 1 | 1 | 1234 |" in md, md


def check_onnx_replaced(tmp: Path, out: Outcome) -> None:
    import onnx

    model = onnx.load(str(tmp / "old.onnx"))
    dims = [d.dim_value or d.dim_param for d in model.graph.input[0].type.tensor_type.shape.dim]
    assert dims == ["batch", 2, 128, 128], dims  # grey P1 + P2, dynamic batch: the graph's documented input
    assert not [p for p in os.listdir(tmp) if p.startswith(".tmp-")], "a temporary file was left behind"


def check_stream_csv(tmp: Path, out: Outcome) -> None:
    from prgflow.autopilot.optical_flow_rad import OpticalFlowRad

    with open(tmp / "s.csv", newline="") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
    assert reader.fieldnames == list(OpticalFlowRad.field_names())
    sent = int(re.search(r"sent (\d+) OPTICAL_FLOW_RAD", out.stdout).group(1))
    assert len(rows) == sent >= 5
    t = [int(float(r["time_usec"])) for r in rows]
    dt = [int(float(r["integration_time_us"])) for r in rows]
    # each message integrates the flow since the one before (microseconds, rounded)
    assert all(abs(b - a - d) <= 1 for a, b, d in zip(t, t[1:], dt[1:])), "integration time is not the time between messages"
    assert all(0 <= float(r["quality"]) <= 255 for r in rows)


def check_table_list(tmp: Path, out: Outcome) -> None:
    from prgflow.experiments.report import known_names

    assert out.stdout.split() == known_names()


def check_recommend(tmp: Path, out: Outcome) -> None:
    lines = out.stdout.splitlines()
    assert any("m2" in ln and "rejected" in ln for ln in lines), out.stdout  # 3 px > 2.5 px
    assert any("m1" in ln and "| ok" in ln for ln in lines), out.stdout


# ---------------------------------------------------------------- API-style cases: the CLI's failure reports
def cli(argv: Sequence[str], **env: str) -> tuple[int, str, str]:
    """``prgflow ARGV`` in this process: (exit status, stdout, stderr)."""
    from prgflow.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), mock.patch.dict(os.environ, env):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


def one_error_line(stderr: str, command: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"prgflow {command}: error: "), stderr
    return lines[0]


def crash_reported(tmp: Path) -> None:
    with mock.patch("prgflow.model_table.model_rows", side_effect=RuntimeError("boom\nsecond line")):
        rc, _, err = cli(["models"], XDG_CACHE_HOME=str(tmp / "cache"))
    assert rc == 1
    line = one_error_line(err, "models")
    m = re.fullmatch(r"prgflow models: error: unexpected RuntimeError: boom second line \(full report written to (.+)\)", line)
    assert m, line
    report = Path(m.group(1))
    assert report.parent == tmp / "cache" / "prgflow" and report.is_file()
    text = report.read_text()
    assert "Traceback (most recent call last)" in text and "RuntimeError: boom" in text and "command: prgflow models" in text


def crash_report_unwritable(tmp: Path) -> None:
    a_file(tmp)
    with mock.patch("prgflow.model_table.model_rows", side_effect=ValueError("bad")), \
            mock.patch("prgflow.cli.main.report_dirs", return_value=[str(tmp / "f" / "cache")]):
        rc, _, err = cli(["models"])
    assert rc == 1
    assert "unexpected ValueError: bad (no report could be written" in one_error_line(err, "models")


def crash_verbose_traceback(tmp: Path) -> None:
    with mock.patch("prgflow.model_table.model_rows", side_effect=RuntimeError("boom")):
        rc, _, err = cli(["-v", "models"], XDG_CACHE_HOME=str(tmp / "cache"))
    assert rc == 1 and "Traceback (most recent call last)" in err  # -v: the developer's view
    assert err.strip().splitlines()[-1].startswith("prgflow models: error: unexpected RuntimeError: boom")


def disk_full(tmp: Path) -> None:
    target = str(tmp / "rows.json")
    with mock.patch("prgflow.cli.options.write_json_atomic", side_effect=OSError(28, "No space left on device", target)):
        rc, _, err = cli(["models", "--pattern", "vanilla4-t2s2-small-half", "--json", target])
    assert rc == 1
    assert f"No space left on device: {target}" in one_error_line(err, "models")


def interrupted(tmp: Path) -> None:
    with mock.patch("prgflow.model_table.model_rows", side_effect=KeyboardInterrupt):
        rc, _, err = cli(["models"])
    assert rc == 130 and err.strip() == "prgflow models: interrupted"


def optional_missing(tmp: Path) -> None:
    err_obj = ModuleNotFoundError("No module named 'onnxruntime'", name="onnxruntime")
    with mock.patch("prgflow.model_table.model_rows", side_effect=err_obj):
        rc, _, err = cli(["models"])
    assert rc == 1
    line = one_error_line(err, "models")
    assert "'onnxruntime'" in line and "prgflow[onnx]" in line, line


def prgflow_error_is_exit_2(tmp: Path) -> None:
    from prgflow.errors import DataError

    with mock.patch("prgflow.model_table.model_rows", side_effect=DataError("rows.csv: damaged\nline two")):
        rc, _, err = cli(["models"])
    assert rc == 2 and one_error_line(err, "models") == "prgflow models: error: rows.csv: damaged line two"


def failed_export_keeps_old_file(tmp: Path) -> None:
    """A parity failure after the graph was written must leave the user's existing file untouched."""
    junk_onnx(tmp)
    with mock.patch("prgflow.deploy.onnx_export.parity", return_value=1.0):
        rc, _, err = cli(["export", TINY, "--out", str(tmp / "old.onnx")])
    assert rc == 2 and "differ" in one_error_line(err, "export")
    assert (tmp / "old.onnx").read_bytes() == b"an older export the user keeps\n"
    assert not [p for p in os.listdir(tmp) if p.startswith(".tmp-")], "a temporary file was left behind"


def python_dash_m(tmp: Path) -> None:
    from importlib.metadata import version

    out = subprocess.run([sys.executable, "-m", "prgflow", "--version"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == f"prgflow {version('prgflow')}", out


def help_without_torch(tmp: Path) -> None:
    code = ("import sys, contextlib, io\nfrom prgflow.cli.main import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    try:\n        main(['--help'])\n    except SystemExit:\n        pass\n"
            "heavy = [m for m in ('torch', 'cv2', 'numpy') if m in sys.modules]\nprint(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "", (out.stdout, out.stderr)


def api(id_: str, fn: Callable[[Path], None]) -> Case:
    return Case(id_, "cli", fn, expect="ok")


# ---------------------------------------------------------------- the table
def _nothing_written(tmp: Path) -> None:
    assert not list(tmp.iterdir()), f"written before the bad option was refused: {sorted(os.listdir(tmp))}"


def err(id_: str, argv: Sequence[str], match: str, setup: Callable[[Path], None] | None = None) -> Case:
    return Case(id_, "cli", tuple(argv), setup=setup, expect="error", match=match)


def ok(id_: str, argv: Sequence[str], check=None, setup=None, may_change: tuple[str, ...] = ()) -> Case:
    return Case(id_, "cli", tuple(argv), setup=setup, expect="ok", check=check, may_change=may_change)


CASES: list[Case] = [
    # top level
    err("cli-no-command", [], r"give a COMMAND"),
    err("cli-verbose-only", ["-v"], r"give a COMMAND"),
    err("cli-unknown-command", ["nonsense"], r"invalid choice: 'nonsense'"),
    err("cli-unknown-top-option", ["--frobnicate"], r"unrecognized arguments|COMMAND"),
    ok("cli-version", ["--version"], check_version),
    ok("cli-help", ["--help"], check_help),
    api("cli-python-m-version", python_dash_m),
    api("cli-help-imports-no-torch", help_without_torch),
    api("cli-unexpected-exception-report", crash_reported),
    api("cli-unexpected-report-unwritable", crash_report_unwritable),
    api("cli-unexpected-verbose-traceback", crash_verbose_traceback),
    api("cli-oserror-names-path", disk_full),
    api("cli-keyboard-interrupt-130", interrupted),
    api("cli-missing-optional-package", optional_missing),
    api("cli-prgflow-error-exit-2", prgflow_error_is_exit_2),
    # bench
    err("bench-no-benchmark", ["bench"], r"give a BENCHMARK"),
    err("bench-unknown-benchmark", ["bench", "nonsense"], r"invalid choice"),
    err("bench-classical-n-negative", ["bench", "classical", "--n", "-3"], r"--n: must be an integer >= 1"),
    err("bench-classical-n-word", ["bench", "classical", "--n", "ten"], r"--n: .*'ten'"),
    err("bench-classical-json-folder", ["bench", "classical", "--n", "1", "--json", "{tmp}"], r"--json .*is a folder"),
    err("bench-classical-json-under-file", ["bench", "classical", "--n", "1", "--json", "{tmp}/f/x.json"], r"--json .*is a file", a_file),
    err("bench-classical-markdown-under-file", ["bench", "classical", "--n", "1", "--markdown", "f/t.md"], r"--markdown", a_file),
    err("bench-classical-same-file", ["bench", "classical", "--n", "1", "--json", "o", "--markdown", "o"], r"both name"),
    err("bench-classical-unknown-method", ["bench", "classical", "--n", "1", "--methods", "fft,nosuch"], r"--methods.*'nosuch'.*fft"),
    err("bench-classical-unknown-gamma", ["bench", "classical", "--n", "1", "--gammas", "gamma3"], r"--gammas.*gamma3"),
    err("bench-classical-seed-negative", ["bench", "classical", "--n", "1", "--seed", "-1"], r"--seed: must be an integer >= 0"),
    err("bench-classical-source-negative-count", ["bench", "classical", "--n", "1", "--source", "procedural:-2"],
        r"'procedural:-2': N must be a positive whole number"),
    err("bench-robustness-seed-negative", ["bench", "robustness", "--n", "1", "--seed", "-1"], r"--seed: must be an integer >= 0"),
    err("cli-eval-n-does-not-fit-in-memory", ["eval", "identity", "--n", "100000000"], r"n=100000000 pairs would not fit in memory"),
    err("cli-eval-source-count-word", ["eval", "identity", "--n", "3", "--source", "procedural:abc"], r"'procedural:abc': N must be"),
    ok("bench-classical-identity-ok", ["bench", "classical", "--n", "2", "--methods", "identity", "--gammas", "gamma1",
                                       "--json", "c.json", "--markdown", "c.md"], check_classical_identity),
    err("bench-pairs-seconds-zero", ["bench", "pairs", "--seconds", "0"], r"--seconds: must be a finite number > 0"),
    err("bench-pairs-seconds-nan", ["bench", "pairs", "--seconds", "nan"], r"--seconds.*'nan'"),
    err("bench-pairs-batch-zero", ["bench", "pairs", "--batch-size", "0"], r"--batch-size"),
    err("bench-pairs-refresh-negative", ["bench", "pairs", "--refresh-every", "-1"], r"--refresh-every"),
    err("bench-pairs-json-folder", ["bench", "pairs", "--json", "."], r"--json"),
    err("bench-confidence-unknown-estimator", ["bench", "confidence", "--estimators", "nosuch", "--n", "2"], r"--estimators.*nosuch"),
    err("bench-confidence-unknown-refined", ["bench", "confidence", "--estimators", "nosuch+lk", "--n", "2"], r"--estimators.*nosuch"),
    err("bench-confidence-no-estimator", ["bench", "confidence", "--estimators", ",", "--n", "2"], r"--estimators: no name"),
    err("bench-confidence-n-zero", ["bench", "confidence", "--n", "0"], r"--n"),
    err("bench-confidence-good-px-inf", ["bench", "confidence", "--good-px", "inf"], r"--good-px"),
    err("bench-confidence-png-suffix", ["bench", "confidence", "--png", "{tmp}/plot.txt", "--n", "2"], r"--png .*plot\.txt: a plot is written as"),
    err("bench-confidence-calibration-under-file", ["bench", "confidence", "--write-calibration", "f/c.json"],
        r"--write-calibration", a_file),
    err("bench-confidence-png-folder", ["bench", "confidence", "--png", "{tmp}"], r"--png .*folder"),
    err("bench-speed-unknown-runtime", ["bench", "speed", "--runtimes", "torch,bogus"], r"--runtimes.*'bogus'.*ort-fp32"),
    err("bench-speed-threads-garbage", ["bench", "speed", "--threads", "1,x"], r"--threads '1,x'"),
    err("bench-speed-threads-negative", ["bench", "speed", "--threads", "-2"], r"--threads.*>= 0"),
    err("bench-speed-batches-negative", ["bench", "speed", "--batches", "-1"], r"--batches.*>= 1"),
    err("bench-speed-batches-empty", ["bench", "speed", "--batches", ""], r"--batches: empty"),
    err("bench-speed-unknown-arch", ["bench", "speed", "--archs", "resnet,foo"], r"--archs.*'foo'"),
    err("bench-speed-unknown-size", ["bench", "speed", "--sizes", "huge"], r"--sizes.*'huge'"),
    err("bench-speed-bad-resolution", ["bench", "speed", "--resolutions", "100"], r"resolution"),
    err("bench-speed-unknown-isa", ["bench", "speed", "--isa", "avx9"], r"--isa.*avx9"),
    err("bench-speed-unknown-baseline", ["bench", "speed", "--baselines", "orb,nope"], r"--baselines.*nope"),
    err("bench-speed-unknown-model", ["bench", "speed", "--models", "nosuchnet"], r"nosuchnet"),
    err("bench-speed-repeats-zero", ["bench", "speed", "--repeats", "0"], r"--repeats"),
    err("bench-speed-round-negative", ["bench", "speed", "--round-s", "-0.1"], r"--round-s"),
    err("bench-speed-sweeps-suffix", ["bench", "speed", "--sweeps", "plot.txt"], r"--sweeps plot.txt.*\.png"),
    err("bench-speed-csv-under-file", ["bench", "speed", "--csv", "f/r.csv"], r"--csv", a_file),
    err("bench-speed-workdir-is-file", ["bench", "speed", "--workdir", "f"], r"--workdir f: is a file", a_file),
    err("bench-speed-from-json-missing", ["bench", "speed", "--from-json", "nope.json"], r"--from-json nope.json: no such file"),
    err("bench-speed-from-json-garbage", ["bench", "speed", "--from-json", "speed.json"], r"--from-json .*not a JSON",
        text_file("speed.json", "{not json")),
    err("bench-speed-from-json-no-rows", ["bench", "speed", "--from-json", "speed.json"], r"--from-json .*rows", speed_json(None)),
    err("bench-speed-from-json-row-keys", ["bench", "speed", "--from-json", "speed.json"], r"row 0 lacks.*latency_ms",
        speed_json([{"model": "m", "runtime": "torch"}])),
    err("bench-speed-from-json-null-number", ["bench", "speed", "--from-json", "speed.json"], r"row 0 has no number in pairs_per_s",
        speed_json([{**GOOD_ROW, "pairs_per_s": None}])),
    ok("bench-speed-from-json-ok", ["bench", "speed", "--from-json", "speed.json", "--markdown", "s.md"], check_from_json,
       speed_json([GOOD_ROW])),
    err("bench-profile-unknown-runtime", ["bench", "profile", TINY, "--runtimes", "tensorrt"], r"--runtimes.*tensorrt.*onnxruntime"),
    err("bench-profile-runs-zero", ["bench", "profile", TINY, "--runs", "0"], r"--runs"),
    err("bench-profile-threads-zero", ["bench", "profile", TINY, "--threads", "0"], r"--threads"),
    err("bench-profile-json-under-file", ["bench", "profile", TINY, "--json", "f/p.json"], r"--json", a_file),
    err("bench-accuracy-unknown-runtime", ["bench", "accuracy", TINY, "--runtimes", "ort-fp32,nope"], r"--runtimes.*'nope'"),
    err("bench-accuracy-unknown-set", ["bench", "accuracy", TINY, "--sets", "gamma3-clean"], r"--sets.*gamma3-clean"),
    err("bench-accuracy-pairs-zero", ["bench", "accuracy", TINY, "--pairs", "0"], r"--pairs"),
    err("bench-accuracy-threads-negative", ["bench", "accuracy", TINY, "--threads", "-1"], r"--threads"),
    err("bench-accuracy-markdown-folder", ["bench", "accuracy", TINY, "--markdown", "."], r"--markdown"),
    # export
    err("export-opset-too-low", ["export", TINY, "--opset", "12"], r"--opset 12.*GridSample"),
    err("export-opset-too-high", ["export", TINY, "--opset", "99"], r"--opset 99"),
    err("export-opset-word", ["export", TINY, "--opset", "latest"], r"--opset"),
    err("export-static-batch-negative", ["export", TINY, "--static-batch", "-4"], r"--static-batch"),
    err("export-calibration-pairs-zero", ["export", TINY, "--format", "onnx-int8", "--calibration-pairs", "0"], r"--calibration-pairs"),
    Case("export-calibration-unknown-source", "cli", ("export", TINY, "--format", "onnx-int8", "--calibration", "nowhere", "--out", "{tmp}/m.onnx"),
         match=r"--calibration nowhere: unknown image source", check=lambda tmp, out: _nothing_written(tmp)),
    err("export-accuracy-pairs-negative", ["export", TINY, "--accuracy-pairs", "-1"], r"--accuracy-pairs"),
    err("export-unknown-format", ["export", TINY, "--format", "coreml"], r"--format.*coreml"),
    err("export-unknown-model", ["export", "nosuchmodel"], r"nosuchmodel"),
    err("export-bad-model-spec", ["export", "vanilla:small:Tx2,Sx2:quarter"], r"fourth field"),
    err("export-out-wrong-suffix", ["export", TINY, "--out", "m.tflite"], r"--out m.tflite.*\.onnx"),
    err("export-out-over-weights", ["export", "model.safetensors", "--out", "model.safetensors"], r"--out model.safetensors", weights),
    err("export-out-folder", ["export", TINY, "--out", "{tmp}/"], r"--out"),
    err("export-out-under-file", ["export", TINY, "--out", "f/m.onnx"], r"--out f/m.onnx.*is a file", a_file),
    err("export-tensor-report-needs-tflite-int8", ["export", TINY, "--tensor-report", "r.csv"], r"--tensor-report.*tflite-int8"),
    err("export-float-head-needs-onnx-int8", ["export", TINY, "--float-head"], r"--float-head.*onnx-int8"),
    ok("export-replaces-existing-atomically", ["export", TINY, "--out", "old.onnx"], check_onnx_replaced, junk_onnx,
       may_change=("old.onnx",)),
    api("export-failed-parity-keeps-old-file", failed_export_keeps_old_file),
    # stream
    err("stream-no-mavlink", ["stream"], r"--mavlink"),
    err("stream-bad-mavlink", ["stream", "--mavlink", "bogus"], r"--mavlink 'bogus'"),
    err("stream-every-zero", ["stream", *MAV, "--every", "0"], r"--every"),
    err("stream-threads-zero", ["stream", *MAV, "--threads", "0"], r"--threads"),
    err("stream-duration-negative", ["stream", *MAV, "--duration", "-5"], r"--duration"),
    err("stream-duration-nan", ["stream", *MAV, "--duration", "nan"], r"--duration"),
    err("stream-system-id-range", ["stream", *MAV, "--system-id", "300"], r"--system-id must be 1-255"),
    err("stream-csv-under-file", ["stream", *MAV, "--csv", "f/s.csv"], r"--csv f/s.csv", a_file),
    err("stream-csv-folder", ["stream", *MAV, "--csv", "."], r"--csv \.: is a folder"),
    err("stream-log-missing", ["stream", *MAV, "--log", "no/such/flight"], r"--log no/such/flight: no such folder"),
    err("stream-duration-with-log", ["stream", *MAV, "--log", ".", "--duration", "2"], r"--duration.*--log"),
    err("stream-unknown-estimator", ["stream", *MAV, "--estimator", "nosuch"], r"nosuch"),
    ok("stream-oracle-tiny-ok", ["stream", *MAV, "--estimator", "oracle", "--rate", "max", "--duration", "0.5", "--csv", "s.csv"],
       check_stream_csv),
    # eval
    err("eval-n-zero", ["eval", "fft", "--n", "0"], r"--n: must be an integer >= 1"),
    err("eval-unknown-model", ["eval", "nosuch", "--n", "2"], r"'nosuch'"),
    err("eval-unknown-set", ["eval", "fft", "--sets", "gamma9-clean"], r"--sets.*gamma9-clean"),
    err("eval-json-folder", ["eval", "fft", "--n", "2", "--json", "."], r"--json \.: is a folder"),
    err("eval-json-under-file", ["eval", "fft", "--n", "2", "--json", "f/e.json"], r"--json f/e.json", a_file),
    ok("eval-identity-ok", ["eval", "identity", "--n", "3", "--sets", "gamma1-clean", "--json", "e.json"], check_eval_identity),
    # experiments
    err("cli-experiments-unknown-table", ["experiments", "Nope"], r"unknown table 'Nope'.*DiffWarping"),
    err("cli-experiments-lr-negative", ["experiments", "DiffWarping", "--lr", "-1"], r"--lr"),
    err("cli-experiments-lr-nan", ["experiments", "DiffWarping", "--lr", "nan"], r"--lr"),
    err("cli-experiments-steps-zero", ["experiments", "DiffWarping", "--budget-steps", "0"], r"--budget-steps"),
    err("cli-experiments-jobs-zero", ["experiments", "DiffWarping", "--jobs", "0"], r"--jobs"),
    err("cli-experiments-out-under-file", ["experiments", "DiffWarping", "--out", "f/results"], r"--out f/results", a_file),
    err("cli-experiments-runs-dir-is-file", ["experiments", "DiffWarping", "--runs-dir", "f"], r"--runs-dir f: is a file", a_file),
    ok("cli-experiments-list", ["experiments", "list"], check_table_list),
    # models
    err("cli-models-pattern-no-match", ["models", "--pattern", "zzz*"], r"--pattern 'zzz\*' matches no"),
    err("cli-models-pretrained-pattern-no-match", ["models", "--pretrained", "--pattern", "zzz*"], r"--pattern"),
    err("cli-models-markdown-needs-pretrained", ["models", "--markdown"], r"--markdown.*--pretrained"),
    err("cli-models-json-folder", ["models", "--json", "."], r"--json"),
    ok("cli-models-json-replaces-file", ["models", "--pattern", "vanilla4-t2s2-small-half", "--json", "f"], check_models_json,
       a_file, may_change=("f",)),
    # recommend
    err("cli-recommend-max-error-zero", ["recommend", "--max-error", "0"], r"--max-error"),
    err("cli-recommend-size-negative", ["recommend", "--size", "-250"], r"--size"),
    err("cli-recommend-weight-inf", ["recommend", "--weight", "inf"], r"--weight"),
    err("cli-recommend-plot-suffix", ["recommend", "--fps", "tiny:m=5", "--plot", "p.txt"], r"--plot p.txt"),
    err("cli-recommend-plot-under-file", ["recommend", "--plot", "f/p.png"], r"--plot", a_file),
    err("cli-recommend-measured-missing", ["recommend", "--measured", "nope.json"], r"--measured nope.json"),
    err("cli-recommend-measured-garbage", ["recommend", "--measured", "m.json"], r"m.json", text_file("m.json", "\x00\x01garbage")),
    err("cli-recommend-measured-rows-without-keys", ["recommend", "--measured", "m.json"], r"--measured m.json: malformed",
        text_file("m.json", '{"rows": [{"batch": 1}]}')),
    err("cli-recommend-errors-missing", ["recommend", "--errors", "e.csv"], r"--errors e.csv"),
    err("cli-recommend-errors-word", ["recommend", "--fps", "nanopi:m=5", "--errors", "e.csv"], r"--errors e.csv: malformed",
        text_file("e.csv", "model,avg_error\nm,lots\n")),
    err("cli-recommend-fps-nan", ["recommend", "--fps", "nanopi:m=nan"], r"--fps 'nanopi:m=nan'"),
    err("cli-recommend-error-negative", ["recommend", "--fps", "nanopi:m=5", "--error", "m=-1"], r"finite numbers >= 0"),
    err("cli-recommend-board-spec-negative", ["recommend", "--board-spec", "x:weight=-1,volume=1,power=1"], r"--board-spec"),
    ok("cli-recommend-rule-ok", ["recommend", "--weight", "100", "--volume", "100", "--power", "10",
                                 "--board-spec", "tiny:weight=10,volume=10,power=1", "--fps", "tiny:m1=10", "--fps", "tiny:m2=20",
                                 "--error", "m1=1", "--error", "m2=3"], check_recommend),
    # warp-gradient
    err("cli-warp-gradient-batches-zero", ["warp-gradient", "resnet4-t2s2-large", "--batches", "0"], r"--batches"),
    err("cli-warp-gradient-batch-size-negative", ["warp-gradient", "resnet4-t2s2-large", "--batch-size", "-8"], r"--batch-size"),
    err("cli-warp-gradient-weight-negative", ["warp-gradient", "resnet4-t2s2-large", "--block-loss-weight", "-1"], r"--block-loss-weight"),
    err("cli-warp-gradient-unknown-gamma", ["warp-gradient", "resnet4-t2s2-large", "--gamma", "gamma7"], r"--gamma"),
    err("cli-warp-gradient-json-under-file", ["warp-gradient", "resnet4-t2s2-large", "--json", "f/g.json"], r"--json", a_file),
    err("cli-warp-gradient-unknown-model", ["warp-gradient", "nosuchmodel"], r"nosuchmodel"),
]
