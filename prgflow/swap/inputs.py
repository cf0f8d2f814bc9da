"""Read FPS and error figures for the recommender (I/O layer of :mod:`prgflow.swap`)."""

from __future__ import annotations

import csv
import json

from prgflow.errors import DataError, InputError
from prgflow.swap.recommend import FpsEntry
from prgflow.swap.tables import Board


def fps_from_speed_json(path: str, board_name: str, batch: int = 1) -> list[FpsEntry]:
    """Best-thread FPS per (model, runtime) at ``batch`` from ``prgflow bench speed --json``."""
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, ValueError) as err:
        raise DataError(f"cannot read benchmark results {path}: {err}") from None
    rows = doc["rows"] if isinstance(doc, dict) else doc
    best: dict[tuple[str, str], float] = {}
    for r in rows:
        if int(r.get("batch", 1)) != batch or r.get("kind", "deep") != "deep":
            continue
        key = (str(r["model"]), str(r["runtime"]))
        best[key] = max(best.get(key, 0.0), float(r["pairs_per_s"]))
    if not best:
        raise DataError(f"{path} has no batch-{batch} rows of deep models")
    return [FpsEntry(board_name, m, rt, fps, "measured") for (m, rt), fps in sorted(best.items())]


def parse_fps(text: str) -> FpsEntry:
    """``BOARD:MODEL[@RUNTIME]=FPS`` as typed on the command line."""
    try:
        lhs, fps = text.rsplit("=", 1)
        board, model = lhs.split(":", 1)
        model, _, runtime = model.partition("@")
        return FpsEntry(board.strip(), model.strip(), runtime.strip() or "entered", float(fps), "user")
    except ValueError:
        raise InputError(f"cannot parse --fps {text!r}; write BOARD:MODEL[@RUNTIME]=FPS, e.g. nanopi:resnet:small:T2S2@int8=42") from None


def parse_board_spec(text: str) -> Board:
    """``NAME:weight=G,volume=CM3,power=W`` for a board not in the paper's table."""
    try:
        name, fields = text.split(":", 1)
        kv = dict(item.split("=", 1) for item in fields.split(","))
        return Board(name.strip(), float(kv["weight"]), float(kv["volume"]), float(kv["power"]), "user")
    except (ValueError, KeyError):
        raise InputError(f"cannot parse --board-spec {text!r}; write NAME:weight=G,volume=CM3,power=W") from None


def read_errors(path: str) -> dict[str, float]:
    """Average errors per network from a CSV with ``model`` and ``avg_error`` or ``e_scale``+``e_trans`` (paper px)."""
    try:
        with open(path, encoding="utf-8", newline="") as f:
            rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    except OSError as err:
        raise DataError(f"cannot read error table {path}: {err}") from None
    out = {}
    for r in rows:
        if "model" not in r:
            raise InputError(f"{path}: needs a 'model' column")
        if r.get("avg_error"):
            out[r["model"]] = float(r["avg_error"])
        elif r.get("e_scale") and r.get("e_trans"):
            out[r["model"]] = (float(r["e_scale"]) + float(r["e_trans"])) / 2
        else:
            raise InputError(f"{path}: row {r['model']!r} needs avg_error or e_scale and e_trans")
    return out
