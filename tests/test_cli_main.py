"""The top-level command line: light start-up, one table of commands, failures as one line."""

from __future__ import annotations

import argparse
import importlib
import subprocess
import sys

import pytest

from prgflow.cli import main as cli_main
from prgflow.cli.main import SUBCOMMANDS, build_parser, command_of, main, one_line


def test_import_and_top_level_parser_do_not_import_torch():
    code = ("import sys\nimport prgflow.cli.main as m\nm.build_parser()\nm.build_parser('nonsense')\n"
            "print(','.join(k for k in ('torch', 'cv2', 'onnx', 'onnxruntime', 'matplotlib') if k in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"heavy modules imported at start-up: {out.stdout.strip()}"


def test_only_the_invoked_command_is_imported():
    code = ("import sys\nimport prgflow.cli.main as m\nm.build_parser('recommend')\n"
            "print(','.join(sorted(k for k in sys.modules if k.startswith('prgflow.cli.') and k != 'prgflow.cli.main')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert set(out.stdout.strip().split(",")) <= {"prgflow.cli.recommend", "prgflow.cli.options"}, out.stdout


@pytest.mark.parametrize("name", list(SUBCOMMANDS))
def test_table_help_is_the_help_the_module_registers(name):
    """`prgflow --help` lists the table's line without importing the module: it must say what the module says."""
    module, help_line = SUBCOMMANDS[name]
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    importlib.import_module(module).add_parser(sub)
    registered = {a.dest: a.help for a in sub._choices_actions}
    assert registered == {name: help_line}


def test_command_of_skips_top_level_options():
    assert command_of(["-v", "bench", "speed", "--n", "3"]) == "bench"
    assert command_of(["--version"]) is None
    assert command_of([]) is None
    assert command_of(["--", "bench"]) is None


def test_a_missing_module_of_ours_fails_loudly(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(SUBCOMMANDS, "ghost", ("prgflow.cli.no_such_module", "a command whose module is gone"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert main(["ghost"]) == 1
    line = capsys.readouterr().err.strip()
    assert line.startswith("prgflow ghost: error: unexpected ModuleNotFoundError: No module named 'prgflow.cli.no_such_module'")
    assert "full report written to" in line and "\n" not in line


def test_a_missing_sub_benchmark_module_fails_loudly(monkeypatch, tmp_path, capsys):
    from prgflow.cli import bench

    monkeypatch.setitem(bench.SUB_BENCHMARKS, "ghost", "prgflow.cli.no_such_bench:add_parser")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert main(["bench", "classical", "--n", "1"]) == 1
    assert "No module named 'prgflow.cli.no_such_bench'" in capsys.readouterr().err


def test_report_goes_to_temp_folder_when_the_cache_is_unwritable(monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))  # <file>/prgflow cannot be made
    monkeypatch.setattr(cli_main.tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    try:
        raise RuntimeError("boom")
    except RuntimeError as err:
        path = cli_main.write_crash_report(err, ["models"])
    assert path is not None and path.startswith(str(tmp_path / "tmp" / "prgflow"))
    assert "RuntimeError: boom" in open(path, encoding="utf-8").read()


def test_one_line_joins_and_cuts():
    assert one_line("a\n  b\n\nc") == "a b c"
    assert len(one_line("x" * 1000)) == 400


def test_no_command_is_a_usage_error(capsys):
    assert main([]) == 2
    err = capsys.readouterr().err
    assert "give a COMMAND" in err and "warp-gradient" in err


def test_build_parser_registers_the_full_parser_of_the_command_only():
    parser = build_parser("recommend")
    args = parser.parse_args(["recommend", "--max-error", "1.5"])
    assert args.max_error == 1.5 and callable(args.func)
    with pytest.raises(SystemExit):  # the other commands are listed, not parsed
        build_parser(None).parse_args(["recommend", "--max-error", "1.5"])


def test_number_types_refuse_what_a_command_cannot_use():
    from prgflow.cli.options import nonneg_int, positive_float, positive_int

    assert positive_int("3") == 3 and nonneg_int("0") == 0 and positive_float("0.5") == 0.5
    for parse, text in ((positive_int, "0"), (positive_int, "2.5"), (nonneg_int, "-1"),
                        (positive_float, "0"), (positive_float, "nan"), (positive_float, "inf"), (positive_float, "-1e-9")):
        with pytest.raises(argparse.ArgumentTypeError, match=repr(text)):
            parse(text)


def test_int_list_and_check_outputs_name_the_option(tmp_path):
    from prgflow.cli.options import check_outputs, int_list
    from prgflow.errors import InputError

    assert int_list("--threads", " 1, 0,4 ", 0) == (1, 0, 4)
    with pytest.raises(InputError, match=r"--batches '1,0': every value must be >= 1"):
        int_list("--batches", "1,0", 1)
    (tmp_path / "f").write_text("x")
    args = argparse.Namespace(json=str(tmp_path / "f" / "x.json"), markdown="", out=str(tmp_path / "new" / "dir"))
    with pytest.raises(InputError, match=r"^--json .*is a file"):
        check_outputs(args, files=("json", "markdown"))
    check_outputs(argparse.Namespace(json=str(tmp_path / "a.json"), out=str(tmp_path / "new")), files=("json",), dirs=("out",))
    assert not (tmp_path / "new").exists()  # checking creates nothing


@pytest.mark.skipif(not __import__("os").path.exists("/dev/full"), reason="needs /dev/full (a device that is always full)")
def test_standard_output_that_cannot_be_written_is_one_line():
    with open("/dev/full", "w") as full:
        out = subprocess.run([sys.executable, "-m", "prgflow", "models"], stdout=full,
                             stderr=subprocess.PIPE, text=True, timeout=120)
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert out.returncode == 1, out.stderr
    assert lines == [lines[-1]] and "cannot write to standard output" in lines[-1], out.stderr
    assert "Traceback" not in out.stderr
