"""The experiments runner: tables as data, run caching, cells, writers, the AccCombined numbers."""

from __future__ import annotations

import csv
import io
import os

import numpy as np
import pytest
import torch

from prgflow.cli.main import main as cli_main
from prgflow.data.pairs import to_grey
from prgflow.errors import ConfigError
from prgflow.experiments.acc_combined import accuracy_rows
from prgflow.experiments.report import run_named
from prgflow.experiments.runner import Budget, Runner, represent
from prgflow.experiments.spec import ERROR_COLUMNS, IDENTITY_PAPER, MODEL_COLUMNS, Row, RunSpec, TableSpec, paper_errors
from prgflow.experiments.tables import TABLES
from prgflow.experiments.writers import csv_text, markdown
from prgflow.metrics import summarize
from prgflow.models import ARCHS, parse_warps

torch.set_num_threads(1)
TINY = Budget(steps=2, batch_size=2, eval_pairs=4, source="procedural", lr=1e-3)
SMALL = RunSpec("vanilla", "small", "PSx1", grey=True, input="G")


@pytest.mark.parametrize("name", TABLES.names())
def test_every_table_is_well_formed(name):
    table = TABLES.get(name)
    assert table.rows[0].label == "Identity"
    for row in table.rows:
        assert row.paper or "not in the paper" in row.label, f"{name}/{row.label} has no paper numbers"
        assert set(row.paper) <= {c.key for c in table.columns}
    for spec in table.runs():
        assert spec.arch in ARCHS and parse_warps(spec.warps)
        if spec.teacher is not None:  # teachers are trained first
            assert table.runs().index(spec.teacher) < table.runs().index(spec) or spec.method == "projection"


def test_paper_identity_rows_agree_with_protocol():
    for name in ("DiffWarping", "DiffArchLarge", "DiffArchSmall", "DiffInputs", "DiffLossFunc"):
        assert TABLES.get(name).rows[0].paper == IDENTITY_PAPER
    assert TABLES.get("TradMethods").rows[0].paper["e_scale/gamma1"] == 11.4


def test_run_key_depends_on_spec_and_training_budget_only():
    a = SMALL.key(TINY.training())
    assert a == RunSpec("vanilla", "small", "PSx1", grey=True, input="G").key(TINY.training())
    assert a != RunSpec("vanilla", "small", "PSx2", grey=True, input="G").key(TINY.training())
    assert a != SMALL.key(Budget(steps=3).training())
    assert Budget(eval_pairs=9).training() == Budget(eval_pairs=10).training()
    # detaching the warps is part of the hash, and only when set (earlier runs keep their keys)
    assert "detach_warps" not in Budget().training()
    assert SMALL.key(Budget(detach_warps=True).training()) != SMALL.key(Budget().training())


def test_detach_warps_reaches_the_training_config(tmp_path):
    runner = Runner(Budget(steps=2, detach_warps=True), str(tmp_path))
    assert runner.train_config(SMALL, str(tmp_path / "r")).detach_warps
    assert not Runner(Budget(steps=2), str(tmp_path)).train_config(SMALL, str(tmp_path / "r")).detach_warps


def test_bad_specs_and_names_are_clear_errors(tmp_path):
    with pytest.raises(ConfigError, match="needs a teacher"):
        RunSpec(method="distill")
    with pytest.raises(ConfigError, match="unknown table 'Nope'"):
        run_named("Nope", TINY, str(tmp_path), str(tmp_path), "cmd", "machine")
    with pytest.raises(ConfigError, match="must be >= 1"):
        Runner(Budget(steps=0), str(tmp_path))


def test_represent_grey_and_high_pass():
    from prgflow.data.frozen import frozen_set

    fs = frozen_set("gamma1-clean", 3, source="procedural")
    g3 = represent(fs, "G", 3)
    assert g3.p1.shape[-1] == 3 and np.array_equal(g3.p1[..., 1:2], to_grey(fs.p1))
    flat = type(fs)(**{**fs.__dict__, "p1": np.full_like(fs.p1, 77), "p2": np.full_like(fs.p2, 200)})
    z = represent(flat, "Z(I)", 3)
    assert (z.p1 == 128).all() and (z.p2 == 128).all()  # no high frequencies: mid-grey
    with pytest.raises(ConfigError, match="unknown test input"):
        represent(fs, "C(I)", 3)


def test_runner_trains_once_fills_cells_and_writes_both_columns(tmp_path, monkeypatch):
    table = TableSpec(
        "Tiny", "tiny", "a tiny table", ERROR_COLUMNS + MODEL_COLUMNS,
        (Row("Identity", None, IDENTITY_PAPER), Row("Small", SMALL, paper_errors(3.3, 8.9, 3.1, 14.0, 0.18, 0.21))),
    )
    runner = Runner(TINY, str(tmp_path))
    rows = runner.run_table(table)
    fs = runner.frozen("gamma2-clean")
    ident = summarize(np.zeros_like(fs.labels), fs.labels)
    assert rows[0]["ours"]["e_scale/gamma2"] == pytest.approx(ident.e_scale)
    assert rows[0]["ours"]["flops_g"] is None
    assert 0.1 < rows[1]["ours"]["params_m"] <= 0.2075  # the small budget: <= 0.83 MB of float32
    assert rows[1]["paper"]["e_trans/gamma2"] == 14.0
    assert os.path.isfile(os.path.join(runner.run_dir(SMALL), "done.json"))

    import prgflow.training

    monkeypatch.setattr(prgflow.training, "train", lambda *a, **k: pytest.fail("a cached run was retrained"))
    again = Runner(TINY, str(tmp_path)).run_table(table)
    assert again == rows

    md = markdown(table, rows, ["header line"])
    assert "| E_scale g1 ours | E_scale g1 paper |" in md and "| 14.00 |" in md and "header line" in md
    parsed = list(csv.DictReader(io.StringIO(csv_text(table, rows))))
    assert float(parsed[1]["e_scale/gamma1 paper"]) == 3.3
    assert float(parsed[0]["e_scale/gamma1 ours"]) == pytest.approx(rows[0]["ours"]["e_scale/gamma1"], rel=1e-5)


def test_accuracy_rows_known_values():
    rows = [
        {"label": "Identity", "ours": {"e_scale/gamma1": 10.0, "e_trans/gamma1": 10.0}, "paper": {}},
        {"label": "ResNet4", "ours": {"e_scale/gamma1": 5.0, "e_trans/gamma1": 5.0, "params_m": 0.2, "flops_g": 0.5}, "paper": {}},
    ]
    (acc,) = accuracy_rows(rows, "ours")
    assert acc == {"name": "RN", "acc": 50.0, "acc_per_kparam": 0.25, "acc_per_kop": 1e-4}


def test_cli_lists_tables_and_reports_bad_names(capsys, tmp_path):
    assert cli_main(["experiments", "list"]) == 0
    out = capsys.readouterr().out
    assert "DiffWarping" in out and "AccCombined" in out
    assert cli_main(["experiments", "Nope", "--runs-dir", str(tmp_path), "--out", str(tmp_path)]) == 2
    assert "unknown table" in capsys.readouterr().err


def test_no_train_writes_paper_columns_and_dashes_for_runs_not_done(tmp_path):
    table = TableSpec("Tiny", "tiny", "a tiny table", ERROR_COLUMNS, (Row("Identity", None, IDENTITY_PAPER), Row("Small", SMALL, paper_errors(3.3, 8.9, 3.1, 14.0))))
    rows = Runner(TINY, str(tmp_path), train=False).run_table(table)
    assert rows[1]["ours"]["e_scale/gamma1"] is None and rows[1]["paper"]["e_scale/gamma1"] == 3.3
    assert rows[0]["ours"]["e_scale/gamma1"] > 5  # the identity needs no training
    assert not os.listdir(tmp_path)  # nothing was trained
    assert "| Small | - | 3.30 |" in markdown(table, rows, [])
