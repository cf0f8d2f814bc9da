"""The paper's printed numbers (prgflow.paper): one place, read by every table that compares with them."""

from __future__ import annotations

import pytest

from prgflow.errors import RegistryError
from prgflow.paper import ERRORS, IDENTITY, TABLES, paper_numbers, paper_row, paper_rows, paper_table, paper_value


def test_every_cell_is_one_entry_and_every_row_is_complete() -> None:
    cells = sum(len(t.columns) * len(t.rows) for t in TABLES)
    assert len(paper_numbers()) == cells
    assert len({(p.table, p.row, p.column) for p in paper_numbers()}) == cells  # no cell twice
    assert all(isinstance(p.value, float) or p.value is None for p in paper_numbers())


def test_known_cells_as_printed() -> None:
    assert paper_value("DiffArchLarge", "ResNet4", "e_scale/gamma1") == 1.7
    assert paper_value("DiffArchLarge", "ResNet4", "e_trans/gamma1") == 0.9
    assert paper_value("TradMethods", "fft", "ms_per_pair") == 35.5
    assert paper_value("TradMethods", "identity", "ms_per_pair") is None  # printed "--"
    assert paper_value("DiffCompression", "Projection Loss Student", "e_scale/gamma1/da") == 8.0
    assert paper_value("TrajEval", "circle", "length_m") == 12.21
    assert paper_table("TradMethods").row_label("fft") == "FFT Aligment"  # sic, as printed


def test_the_identity_row_is_the_same_in_every_error_table() -> None:
    for t in TABLES:
        if "Identity" in t.row_keys:
            assert tuple(paper_row(t.name, "Identity")[c] for c in ERRORS if c in t.columns) == IDENTITY, t.name
    assert paper_row("TradMethods", "identity") == {"e_scale/gamma1": 11.4, "e_trans/gamma1": 10.3,
                                                     "e_scale/gamma1/da": 11.4, "e_trans/gamma1/da": 10.3}


def test_rows_the_paper_prints_twice_agree() -> None:
    ps1 = paper_row("DiffWarping", "VanillaNet1 (PSx1)")
    assert paper_row("DiffLossFunc", "Supervised L_s (VanillaNet1)") == ps1
    assert {c: paper_value("DiffCompression", "Teacher from Scratch", c) for c in ERRORS} == {c: ps1[c] for c in ERRORS}
    t2s2 = paper_row("DiffWarping", "VanillaNet4 (Tx2, Sx2)")
    assert paper_row("DiffInputs", "I (I)") == {c: t2s2[c] for c in ERRORS}
    # the one the paper prints differently: VanillaNet4 Tx2,Sx2 large on gamma1 is 2.0 px of E_scale in
    # DiffWarping but 1.9 px in DiffArchLarge and TradMethods (E_trans 1.5 px in all three)
    assert paper_value("DiffArchLarge", "VanillaNet4", "e_scale/gamma1") == paper_value("TradMethods", "supervised", "e_scale/gamma1") == 1.9
    assert t2s2["e_scale/gamma1"] == 2.0


def test_the_homes_read_the_one_place() -> None:
    from prgflow.experiments.tables import TABLES as EXPERIMENTS
    from prgflow.model_table import PAPER_SIZES, PAPER_TARGETS
    from prgflow.odometry.flights import PAPER_TRAJEVAL
    from prgflow.simulation.trajectories import TRAJECTORIES

    assert EXPERIMENTS.get("DiffArchSmall").rows[3].paper == paper_row("DiffArchSmall", "SqueezeNet4")
    assert PAPER_SIZES[("resnet", "large", "Tx2,Sx2")] == (2.12, 0.59)
    assert PAPER_TARGETS["vanilla4-t2s2-large-gamma2"] == ("gamma2", 2.8, 7.2)
    assert PAPER_TRAJEVAL["line"] == (0.06, 0.06, 0.10, 0.09, 3.84)
    assert {n: TRAJECTORIES.get(n).paper_length_m for n in TRAJECTORIES.names()} == {
        n: r["length_m"] for n, r in paper_rows("TrajEval").items()}


def test_unknown_names_are_registry_errors_that_list_the_choices() -> None:
    with pytest.raises(RegistryError, match="DiffWarping"):
        paper_table("DiffWarpings")
    with pytest.raises(RegistryError, match="ResNet4"):
        paper_row("DiffArchLarge", "ResNet5")
    with pytest.raises(RegistryError, match="flops_g"):
        paper_value("DiffArchLarge", "ResNet4", "flops")
