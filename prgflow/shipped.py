"""The shipped models on disk: their list, their files, and the ONNX graphs exported from them.

Layout of a shipped model, ``prgflow/pretrained/NAME/`` (inside the installed
package; nothing is downloaded)::

    model.safetensors   the weights (loaded without pickle)
    config.json         the training config: arch, size, warps, resolution, grey, gamma, ...
    eval.json           its numbers on the frozen sets (``prgflow eval``)
    model.onnx          optional: the lean fp32 ONNX graph of those weights (prgflow.deploy.lean_graph),
    graph.json          with its provenance: the sha256 of the weights it was exported from and its
                        own, the exporter, opset, parity and frozen-set medians (written by
                        ``prgflow export NAME --ship``)

A shipped graph lets the network run under ONNX Runtime without PyTorch (the
base install: ``NAME@ort-fp32``, the default estimator of ``prgflow fly``).
It is used only while the recorded sha256 are the weights' and the graph's
own; a graph exported from other weights, or damaged, is refused with the
command that re-exports it.

JSON and file reads only: no torch, no ONNX.
"""

from __future__ import annotations

import json
import os

from prgflow.errors import CheckpointError
from prgflow.io_utils import read_json_mapping, sha256_file

PRETRAINED_DIR = os.path.join(os.path.dirname(__file__), "pretrained")
MODEL_KEYS = ("arch", "size", "warps")  # what every model's config.json must name
WEIGHTS_FILE, CONFIG_FILE, EVAL_FILE = "model.safetensors", "config.json", "eval.json"
GRAPH_FILE, GRAPH_INFO_FILE = "model.onnx", "graph.json"
GRAPH_RUNTIME = "ort-fp32"  # the runtime a shipped graph stands for: NAME@ort-fp32


def shipped_dir(name: str) -> str:
    """The folder of shipped model ``name`` (whether or not it exists)."""
    return os.path.join(PRETRAINED_DIR, name)


def is_shipped(name: str) -> bool:
    """Whether ``name`` is a shipped model (a folder of prgflow/pretrained with weights)."""
    return (os.sep not in name and not name.startswith(".")
            and os.path.isfile(os.path.join(shipped_dir(name), WEIGHTS_FILE)))


def ships_graph(name: str) -> bool:
    """Whether shipped model ``name`` ships an ONNX graph (the file is there; :func:`shipped_graph` checks it)."""
    return is_shipped(name) and os.path.isfile(os.path.join(shipped_dir(name), GRAPH_FILE))


def read_eval(path: str) -> list:
    """A model's ``eval.json`` (a list of rows); missing -> ``[]``."""
    if not os.path.isfile(path):
        return []
    try:
        with open(path, encoding="utf-8") as f:
            rows = json.load(f)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CheckpointError(f"cannot read eval file {path}: {err}") from None
    return rows if isinstance(rows, list) else []


def shipped_config(name: str) -> dict:
    """The ``config.json`` of shipped model ``name`` (CheckpointError when missing or malformed)."""
    return read_json_mapping(os.path.join(shipped_dir(name), CONFIG_FILE), "model config", MODEL_KEYS)


def list_shipped() -> list[dict]:
    """The shipped models: name, architecture, size, warps, resolution, grey, gamma, steps, eval rows, graph."""
    out = []
    if not os.path.isdir(PRETRAINED_DIR):
        return out
    for name in sorted(os.listdir(PRETRAINED_DIR)):
        if not is_shipped(name):
            continue
        cfg = shipped_config(name)
        out.append({"name": name, "arch": cfg["arch"], "size": cfg["size"], "warps": cfg["warps"],
                    "resolution": int(cfg.get("resolution", 128)), "grey": cfg.get("grey", True),
                    "gamma": cfg.get("gamma"), "trained_steps": cfg.get("trained_steps"),
                    "warm_start_steps": cfg.get("warm_start_steps", 0),
                    "eval": read_eval(os.path.join(shipped_dir(name), EVAL_FILE)),
                    "graph": ships_graph(name)})
    return out


def ship_command(name: str) -> str:
    """The command that (re-)exports the shipped graph of ``name``."""
    return f'prgflow export {name} --format onnx --ship (needs pip install -e ".[onnx]")'


def shipped_graph(name: str) -> tuple[str, dict] | None:
    """``(path of model.onnx, graph.json)`` of shipped model ``name``, or None when it ships no graph.

    Raises :class:`CheckpointError` when the graph's provenance is missing or
    names other weights than the ones shipped beside it (a stale export).
    """
    if not is_shipped(name):
        return None
    d = shipped_dir(name)
    path = os.path.join(d, GRAPH_FILE)
    if not os.path.isfile(path):
        return None
    info = read_json_mapping(os.path.join(d, GRAPH_INFO_FILE), "shipped graph provenance",
                             ("weights_sha256", "graph_sha256"))
    if info["weights_sha256"] != sha256_file(os.path.join(d, WEIGHTS_FILE)):
        raise CheckpointError(f"{path} was exported from other weights than {os.path.join(d, WEIGHTS_FILE)}; "
                              f"re-export it: {ship_command(name)}")
    if info["graph_sha256"] != sha256_file(path):
        raise CheckpointError(f"{path} is damaged or was changed after its export (its sha256 is not the one "
                              f"{GRAPH_INFO_FILE} records); restore it from the package or re-export it: {ship_command(name)}")
    return path, info


__all__ = ["GRAPH_RUNTIME", "MODEL_KEYS", "PRETRAINED_DIR", "is_shipped", "list_shipped", "read_eval",
           "ship_command", "shipped_config", "shipped_dir", "shipped_graph", "ships_graph"]
