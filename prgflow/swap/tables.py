"""The paper's SWAP data: Table "HardwarePlatforms" and Table "QuadConfig".

The CSV files in ``tables/`` are transcriptions of the paper (labelled as such
in their header comments); nothing in them was measured by this project.
Boards can be combined (``"nanopi+coral-usb"``): weights, volumes and powers add.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from functools import lru_cache

from prgflow.errors import DataError, InputError

TABLE_DIR = os.path.join(os.path.dirname(__file__), "tables")


@dataclass(frozen=True)
class Board:
    """A computer (or a stack of them) with its size, weight and power."""

    name: str
    weight_g: float
    volume_cm3: float
    max_power_w: float
    source: str = "paper"  # "paper" (Table HardwarePlatforms) or "user"

    def __add__(self, other: "Board") -> "Board":
        return Board(
            f"{self.name} + {other.name}",
            self.weight_g + other.weight_g,
            self.volume_cm3 + other.volume_cm3,
            self.max_power_w + other.max_power_w,
            self.source if self.source == other.source else "mixed",
        )


@dataclass(frozen=True)
class Quadrotor:
    """One row of Table "QuadConfig" (powers in W, weights in g)."""

    size_mm: float
    propeller_mm: float
    motor: str
    computing_board: str
    computer_weight_g: float
    total_weight_g: float
    auto_thrust_to_weight: float
    auto_hover_power_w: float
    hover_power_w: float
    rho_printed: float


def _read_csv(name: str) -> list[dict[str, str]]:
    path = os.path.join(TABLE_DIR, name)
    try:
        with open(path, encoding="utf-8") as f:
            return list(csv.DictReader(line for line in f if not line.startswith("#")))
    except OSError as err:
        raise DataError(f"cannot read the SWAP table {path}: {err}; reinstall the package") from None


@lru_cache(maxsize=1)
def hardware_table() -> tuple[dict[str, str], ...]:
    """Rows of Table "HardwarePlatforms" as printed (strings; empty = not applicable)."""
    return tuple(_read_csv("hardware.csv"))


@lru_cache(maxsize=1)
def quadrotor_table() -> tuple[Quadrotor, ...]:
    rows = []
    for r in _read_csv("quadrotors.csv"):
        rows.append(
            Quadrotor(
                float(r["size_mm"]), float(r["propeller_mm"]), r["motor"], r["computing_board"],
                float(r["computer_weight_g"]), float(r["total_weight_g"]), float(r["auto_thrust_to_weight"]),
                float(r["auto_hover_power_w"]), float(r["hover_power_w"]), float(r["rho"]),
            )
        )
    return tuple(sorted(rows, key=lambda q: q.size_mm))


# short names for the rows of Table "HardwarePlatforms"
ALIASES: dict[str, str] = {
    "nanopi": "NanoPi Neo Core 2 LTS",
    "bananapi": "BananaPi M2-Zero",
    "coral-dev": "Google Coral Dev Board",
    "coral-usb": "Google Coral Accelerator",
    "tx2": "NVIDIA Jetson TX2",
    "up": "Intel Up Board",
    "laptop": "Laptop",
}


def _paper_boards() -> dict[str, Board]:
    out = {}
    for r in hardware_table():
        vol = float(r["length_mm"]) * float(r["width_mm"]) * float(r["height_mm"]) / 1000.0
        out[r["name"]] = Board(r["name"], float(r["weight_g"]), vol, float(r["max_power_w"]))
    return out


BOARDS: dict[str, Board] = {alias: _paper_boards()[full] for alias, full in ALIASES.items()}


def board(spec: str, extra: dict[str, Board] | None = None) -> Board:
    """A board by alias (``"tx2"``), full paper name, or a ``+``-joined stack."""
    known = {**BOARDS, **{b.name: b for b in BOARDS.values()}, **(extra or {})}
    parts = [p.strip() for p in spec.split("+") if p.strip()]
    if not parts:
        raise InputError("empty board name; use one of " + ", ".join(sorted(BOARDS)))
    out = None
    for p in parts:
        if p not in known:
            raise InputError(f"unknown board {p!r}; use one of {', '.join(sorted(known))} (or define it with --board-spec)")
        out = known[p] if out is None else out + known[p]
    return out  # type: ignore[return-value]
