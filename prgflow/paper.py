"""The paper's printed numbers, in one place and one format: ``(table, row, column) -> value``.

Every number the project compares with the paper comes from here: the experiment tables
(:mod:`prgflow.experiments.tables`), the classical benchmark (:mod:`prgflow.evaluation.tables`), the model
sizes and targets of ``prgflow models`` (:mod:`prgflow.model_table`), the flights of ``prgflow fly``
(:mod:`prgflow.odometry.flights`) and the simulated trajectories' lengths
(:mod:`prgflow.simulation.trajectories`).  They are copied from the paper's tables, never measured.

Each :class:`PaperTable` is written as the paper prints it (one tuple of values per row, in the paper's
column order) and read as :class:`PaperNumber` entries.  Columns use the experiments' keys:
``e_scale/gamma1`` (median E_scale in paper px on gamma1), ``e_trans/gamma2``, ``e_scale/gamma1/da`` (trained
and tested with DA), ``flops_g`` (GFLOPs), ``params_m`` (millions of parameters), ``ms_per_pair``,
``err_x_m`` ... (metres).  ``None`` is a cell the paper leaves empty ("--").  Row keys are the labels the
project uses (the paper's row as printed is the row's ``label``).  Pure data: no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from prgflow.errors import RegistryError

ERRORS = ("e_scale/gamma1", "e_scale/gamma2", "e_trans/gamma1", "e_trans/gamma2")
ERRORS_MODEL = ERRORS + ("flops_g", "params_m")
ERRORS_DA = tuple(f"{c}/da" for c in ERRORS)
IDENTITY = (11.4, 22.8, 10.3, 20.4)  # the identity row every error table of the paper starts with


@dataclass(frozen=True)
class PaperNumber:
    table: str  # the paper's table label (\label{tab:...})
    row: str  # the project's key of the row
    column: str
    value: float | None  # None: the paper's cell is empty


@dataclass(frozen=True)
class PaperTable:
    """One table of the paper: its label, caption, units, columns and rows ``(key, values[, printed label])``."""

    name: str
    caption: str
    units: str
    columns: tuple[str, ...]
    rows: tuple[tuple, ...]
    notes: str = ""

    @property
    def source(self) -> str:
        return f"PRGFlow paper, Table '{self.name}' ({self.caption.rstrip('.')})"

    @property
    def row_keys(self) -> tuple[str, ...]:
        return tuple(r[0] for r in self.rows)

    def row_label(self, key: str) -> str:
        for r in self.rows:
            if r[0] == key:
                return r[2] if len(r) > 2 else key
        raise RegistryError(f"the paper's table {self.name} has no row {key!r}; rows: {', '.join(r[0] for r in self.rows)}")


PX = "paper px (E_scale = |ds| * 90.5, E_trans = 64 * |dt|)"

TABLES: tuple[PaperTable, ...] = (
    PaperTable(
        "DiffWarping", "Quantitative evaluation of different warping combination for Pseudo-similarity estimation.",
        PX, ERRORS_MODEL, (
            ("Identity", (*IDENTITY, None, None)),
            ("VanillaNet1 (PSx1)", (2.4, 15.0, 1.3, 12.5, 0.37, 2.07)),
            ("VanillaNet1 (PSx1) DA", (4.1, 17.7, 2.3, 14.2, 0.37, 2.07)),
            ("VanillaNet2 (PSx2)", (2.2, 9.9, 1.4, 12.4, 0.42, 2.17)),
            ("VanillaNet2 (Sx1, Tx1)", (2.5, 15.2, 1.5, 12.2, 0.46, 2.10)),
            ("VanillaNet2 (Tx1, Sx1)", (2.5, 15.1, 1.5, 12.5, 0.42, 2.15)),
            ("VanillaNet4 (PSx4)", (2.3, 11.9, 1.5, 14.9, 0.42, 2.15)),
            ("VanillaNet4 (Sx2, Tx2)", (2.6, 15.4, 1.6, 12.6, 0.46, 2.08)),
            ("VanillaNet4 (Tx2, Sx2)", (2.0, 8.5, 1.5, 12.5, 0.46, 2.08)),
            ("VanillaNet4 (Tx2, Sx2) trained on gamma2", (2.7, 2.8, 4.6, 7.2, 0.46, 2.08), "VanillaNet4 (Tx2, Sx2) gamma2"),
        )),
    PaperTable(
        "DiffArchLarge", "Quantitative evaluation of different network architectures for Pseudo-similarity estimation "
        "using Tx2, Sx2 warping block for large model (<= 8.3 MB).", PX, ERRORS_MODEL, (
            ("Identity", (*IDENTITY, None, None)),
            ("VanillaNet4", (1.9, 6.4, 1.5, 12.4, 0.46, 2.08)),
            ("ResNet4", (1.7, 15.1, 0.9, 10.1, 0.59, 2.12)),
            ("SqueezeNet4", (2.1, 5.7, 2.2, 13.8, 2.20, 2.12)),
            ("MobileNet4", (4.0, 14.2, 1.6, 12.0, 0.41, 2.04)),
            ("ShuffleNet4", (6.4, 17.4, 3.0, 13.9, 1.20, 2.10)),
        )),
    PaperTable(
        "DiffArchSmall", "Quantitative evaluation of different network architectures for Pseudo-similarity estimation "
        "using Tx2, Sx2 warping block for small model (<= 0.83 MB).", PX, ERRORS_MODEL, (
            ("Identity", (*IDENTITY, None, None)),
            ("VanillaNet4", (3.3, 8.9, 3.1, 14.0, 0.18, 0.21)),
            ("ResNet4", (4.4, 12.5, 2.4, 12.1, 0.20, 0.20)),
            ("SqueezeNet4", (2.4, 5.6, 4.0, 14.9, 0.19, 0.20)),
            ("MobileNet4", (8.3, 18.7, 3.7, 13.4, 0.16, 0.20)),
            ("ShuffleNet4", (8.3, 17.6, 4.6, 15.7, 0.13, 0.21)),
        )),
    PaperTable(
        "DiffInputs", "Quantitative evaluation of different network inputs for Pseudo-similarity estimation using "
        "Tx2, Sx2 warping block for large model (<= 8.3 MB).", PX + "; rows: testing data (training data)", ERRORS, (
            ("Identity", IDENTITY),
            ("I (I)", (2.0, 8.5, 1.5, 12.5)),
            ("G (I)", (1.8, 6.3, 1.5, 12.3)),
            ("G (G)", (2.7, 14.1, 1.6, 12.7)),
            ("Z(I) (Z(I))", (13.1, 9.4, 10.4, 16.0)),
            ("G (Z(I))", (11.8, 20.7, 9.8, 19.8)),
            ("I (Z(I))", (13.1, 22.5, 10.5, 20.1)),
            ("Z(I) (G)", (8.5, 19.8, 4.1, 17.6)),
            ("Z(I) (I)", (17.2, 20.1, 4.2, 17.4)),
        )),
    PaperTable(
        "DiffLossFunc", "Quantitative evaluation of different loss functions for Pseudo-similarity estimation using "
        "PSx1 warping block for large model (<= 8.3 MB).", PX, ERRORS_MODEL, (
            ("Identity", (*IDENTITY, None, None)),
            ("Supervised L_s (VanillaNet1)", (2.4, 15.0, 1.3, 12.5, 0.37, 2.07)),
            ("D_Robust(I, C(I)) (ResSqueezeNet1)", (12.9, 25.2, 7.2, 11.7, 1.01, 2.18)),
            ("D_SSIM(I) (ResSqueezeNet1)", (3.4, 21.2, 6.0, 13.8, 1.01, 2.18)),
            ("D_SSIM(I) + 0.1*L1(C(I)) (ResSqueezeNet1)", (2.0, 16.1, 6.2, 14.6, 1.01, 2.18)),
            ("D_SSIM(I) + 0.1*L1(Z(I)) (ResSqueezeNet1)", (2.7, 16.6, 6.4, 13.6, 1.01, 2.18)),
            ("D_L1(DB(E)) (EVDodgeNet)", (5.4, 17.7, 3.7, 16.5, 4.92, 3.6)),
            ("D_Chab(DB(E)) (EVDodgeNet)", (5.1, 17.1, 3.4, 16.7, 4.92, 3.6)),
            ("Supervised DB(E) (EVDodgeNet)", (4.1, 16.2, 3.3, 15.1, 4.92, 3.6)),
        )),
    PaperTable(
        "DiffCompression", "Quantitative evaluation of different compression methods for Pseudo-similarity estimation "
        "using PSx1 warping.", PX + "; DA columns: trained and tested with data augmentation", ERRORS + ERRORS_DA, (
            ("Identity", IDENTITY + IDENTITY),
            ("Teacher from Scratch", (2.4, 15.0, 1.3, 12.5, 4.3, 17.2, 2.5, 14.1)),
            ("Student from Scratch", (3.5, 9.9, 2.8, 13.2, 4.2, 16.8, 4.2, 16.0)),
            ("Projection Loss Student", (3.7, 10.9, 2.8, 13.1, 8.0, 17.7, 4.2, 15.2)),
            ("Model Distillation Student", (3.8, 12.3, 2.7, 13.4, 7.2, 17.7, 4.0, 15.2)),
        )),
    PaperTable(
        "TradMethods", "Comparison of PRGFlow with different classical methods.",
        PX + "; time in ms per pair, MATLAB on one thread of the authors' desktop PC",
        ("e_scale/gamma1", "e_trans/gamma1", "e_scale/gamma1/da", "e_trans/gamma1/da", "ms_per_pair"), (
            ("identity", (11.4, 10.3, 11.4, 10.3, None), "Identity"),
            ("supervised", (1.9, 1.5, 4.1, 2.3, 1.1), "Supervised L_s"),
            ("fft", (0.3, 0.1, 13.4, 6.0, 35.5), "FFT Aligment"),
            ("surf", (0.4, 0.1, 11.2, 1.3, 17.6), "SURF"),
            ("orb", (0.6, 0.1, 11.5, 1.4, 12.9), "ORB"),
            ("fast", (0.8, 0.2, 12.0, 1.3, 55.9), "FAST"),
            ("brisk", (0.7, 0.2, 13.0, 1.4, 38.7), "Brisk"),
            ("harris", (0.4, 0.1, 10.9, 1.4, 60.2), "Harris"),
        ), notes="gamma1 only. Supervised L_s time is on all cores (the paper's footnote)."),
    PaperTable(
        "TrajEval", "Trajectory evaluation for flight experiments of PRGFlow.",
        "metres: X / Y / Z mean absolute error, RMSE of the 3-D error, trajectory length; the paper's real flights",
        ("err_x_m", "err_y_m", "err_z_m", "rmse_m", "length_m"), (
            ("circle", (0.04, 0.06, 0.14, 0.12, 12.21), "Circle"),
            ("moon", (0.06, 0.08, 0.08, 0.09, 11.67), "Moon"),
            ("line", (0.06, 0.06, 0.10, 0.09, 3.84), "Line"),
            ("figure8", (0.03, 0.03, 0.05, 0.05, 10.91), "Figure8"),
            ("square", (0.04, 0.05, 0.10, 0.08, 10.77), "Square"),
        )),
)


def _check(t: PaperTable) -> PaperTable:
    bad = [r[0] for r in t.rows if len(r[1]) != len(t.columns)]
    if bad:  # a transcription error: caught at import, never a silently shifted column
        raise ValueError(f"paper table {t.name}: rows {bad} do not have {len(t.columns)} values")
    return t


BY_NAME: dict[str, PaperTable] = {t.name: _check(t) for t in TABLES}


def paper_table(name: str) -> PaperTable:
    """The paper's table ``name`` (its ``\\label{tab:NAME}``); RegistryError listing the names."""
    if name not in BY_NAME:
        raise RegistryError(f"no paper table {name!r}; tables: {', '.join(BY_NAME)}")
    return BY_NAME[name]


@lru_cache(maxsize=1)
def paper_numbers() -> tuple[PaperNumber, ...]:
    """Every printed number as ``(table, row, column, value)``, in the paper's order."""
    return tuple(PaperNumber(t.name, r[0], c, v) for t in TABLES for r in t.rows for c, v in zip(t.columns, r[1]))


def paper_row(table: str, row: str, with_empty: bool = False) -> dict[str, float | None]:
    """``{column: value}`` of one row; the paper's empty cells are left out unless ``with_empty``."""
    t = paper_table(table)
    for r in t.rows:
        if r[0] == row:
            return {c: v for c, v in zip(t.columns, r[1]) if with_empty or v is not None}
    t.row_label(row)  # raises, naming the rows
    raise AssertionError  # pragma: no cover


def paper_value(table: str, row: str, column: str) -> float | None:
    """One printed number (``None``: the paper's cell is empty)."""
    values = paper_row(table, row, with_empty=True)
    if column not in values:
        raise RegistryError(f"the paper's table {table} has no column {column!r}; columns: {', '.join(values)}")
    return values[column]


def paper_rows(table: str) -> dict[str, dict[str, float | None]]:
    """``{row: {column: value}}`` of a table (empty cells kept as ``None``), in the paper's order."""
    return {r[0]: paper_row(table, r[0], with_empty=True) for r in paper_table(table).rows}
