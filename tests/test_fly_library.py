"""``prgflow.odometry.fly``: the library behind ``prgflow fly`` (rows, order, fail-fast checks, threads)."""

import json
import subprocess
import sys
import types

import numpy as np
import pytest

from prgflow.cli.main import main
from prgflow.errors import ConfigError, InputError, PRGFlowError
from prgflow.odometry.fly import FlyConfig, fly, torch_threads

LINE = FlyConfig(trajectories=("line",), estimators=("oracle",), duration=4.0)  # 1 m of the line shape


@pytest.fixture(scope="module")
def line_run():
    seen = []
    result = fly(LINE, on_run=lambda run, row: seen.append((run, row)))
    return result, seen


def test_the_oracle_flies_the_line_within_a_few_centimetres(line_run):
    (run,), (row,) = line_run[0].runs, line_run[0].rows
    assert row["trajectory"] == "line" and row["estimator"] == "oracle" and row["fusion"] == "none"
    assert 0.9 < row["length_m"] < 1.2 and row["rmse_m"] < 0.03 and row["failed_pairs"] == 0
    ok = np.isfinite(run.gt_at_est).all(axis=1)  # the row's RMSE is the aligned estimate against the ground truth
    err = run.alignment.apply(run.result.pos[ok]) - run.gt_at_est[ok]
    assert row["rmse_m"] == pytest.approx(np.sqrt(np.mean(np.sum(err**2, axis=1))), rel=1e-9)


def test_on_run_sees_each_run_and_its_row_as_it_finishes(line_run):
    result, seen = line_run
    assert [r for _, r in seen] == result.rows and [run for run, _ in seen] == result.runs


def test_the_rows_are_what_the_cli_writes(line_run, tmp_path):
    js = tmp_path / "rows.json"
    argv = ["fly", "--trajectory", "line", "--duration", "4", "--estimator", "oracle", "--no-plot",
            "--out", str(tmp_path / "fly"), "--json", str(js)]
    assert main(argv) == 0
    (cli_row,) = json.loads(js.read_text())["rows"]
    (row,) = line_run[0].rows
    assert list(cli_row) == list(row)
    assert {k: v for k, v in cli_row.items() if k != "frames_per_s"} == {k: v for k, v in row.items() if k != "frames_per_s"}


def test_runs_come_flight_then_estimator_then_fusion():
    config = FlyConfig(trajectories=("line",), estimators=("oracle",), duration=1.0, camera_noise=(False, True),
                       fusions=("none", "eskf"))
    rows = fly(config).rows
    assert [(r["camera_noise"], r["estimator"], r["fusion"]) for r in rows] == [
        (False, "oracle", "none"), (False, "oracle+eskf", "eskf"), (True, "oracle", "none"), (True, "oracle+eskf", "eskf")]
    assert "fusion_used" in rows[1] and "fusion_used" not in rows[0]
    assert rows[1]["fusion_used"] + rows[1]["fusion_rejected"] + rows[1]["fusion_skipped"] == rows[1]["pairs"]


@pytest.mark.parametrize("config, error", [
    (FlyConfig(estimators=("no-such-net",)), PRGFlowError),
    (FlyConfig(refine_passes=-1), InputError),
    (FlyConfig(every=0), ConfigError),
    (FlyConfig(trajectories=("line",), duration=1000.0), InputError),
])
def test_bad_options_and_names_fail_before_any_flight(monkeypatch, config, error):
    import prgflow.simulation

    def no_flight(*args, **kwargs):
        raise AssertionError("a flight was simulated before the options were checked")

    monkeypatch.setattr(prgflow.simulation, "simulate_flight", no_flight)
    with pytest.raises(error):
        fly(config)


def test_torch_threads_sets_and_restores_an_already_loaded_torch(monkeypatch):
    counts = [8]
    fake = types.SimpleNamespace(get_num_threads=lambda: counts[-1], set_num_threads=counts.append)
    monkeypatch.setitem(sys.modules, "torch", fake)
    with torch_threads(0):
        assert counts[-1] == 1  # at least one
    assert counts[-1] == 8


def test_the_library_does_not_import_torch():
    code = "import sys, prgflow.odometry.fly; from prgflow.odometry.fly import torch_threads\n" \
           "with torch_threads(2): pass\nprint('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
