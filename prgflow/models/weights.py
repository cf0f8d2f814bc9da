"""A model's weights on disk: safetensors read and written without pickle, and the JSON beside them.

Inference (:mod:`prgflow.estimator`) and training (:mod:`prgflow.training.checkpoint`)
both load weights through this module, so inference never imports training.
Every failure is a :class:`CheckpointError` naming the file.
"""

from __future__ import annotations

import json
import os

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from prgflow.errors import CheckpointError
from prgflow.io_utils import atomic_path, read_json_mapping  # noqa: F401 - read_json_mapping is this module's API too
from prgflow.shipped import MODEL_KEYS


def save_weights(model: torch.nn.Module, path: str, metadata: dict | None = None) -> None:
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    with atomic_path(path) as tmp:
        save_file(state, tmp, metadata={k: str(v) for k, v in (metadata or {}).items()})


def read_weights(path: str) -> dict[str, torch.Tensor]:
    """The tensors of a safetensors file; :class:`CheckpointError` naming ``path`` when it cannot be read."""
    if os.path.isdir(path):
        raise CheckpointError(f"{path} is a folder, not a weights file; give its .safetensors file "
                              "(or load the folder with Estimator.from_pretrained)")
    if not os.path.isfile(path):
        raise CheckpointError(f"weights file not found: {path}")
    if os.path.getsize(path) == 0:
        raise CheckpointError(f"{path} is empty (0 bytes), not a safetensors file; re-download or re-train it")
    try:
        return load_file(path)
    except (SafetensorError, OSError, ValueError, RuntimeError, MemoryError, OverflowError) as err:
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise CheckpointError(f"{path} is not a readable safetensors file ({reason}); "
                              "re-download or re-train it") from None


def load_weights(model: torch.nn.Module, path: str) -> None:
    """Load the safetensors file ``path`` into ``model``; a file of another architecture is refused whole."""
    state = read_weights(path)
    own = model.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    shapes = [k for k in own if k in state and own[k].shape != state[k].shape]
    if missing or unexpected or shapes:
        raise CheckpointError(
            f"{path} does not match this model (missing {len(missing)}, unexpected {len(unexpected)}, "
            f"wrong shape {len(shapes)} tensors, e.g. {(missing + unexpected + shapes)[:3]}); "
            "check arch/size/warps/grey in the config"
        )
    model.load_state_dict(state)




def read_model_config(path: str) -> dict:
    """A run's or shipped model's ``config.json``: an object naming ``arch``, ``size`` and ``warps`` (strings)."""
    cfg = read_json_mapping(path, "model config", MODEL_KEYS)
    bad = [k for k in MODEL_KEYS if not isinstance(cfg[k], str)]
    if bad:
        raise CheckpointError(f"model config {path}: {bad[0]} is {cfg[bad[0]]!r}, not a name; restore it or re-train")
    return cfg


def last_weights(run_dir: str) -> str:
    """The weights file that ``run_dir/last.json`` names (checked to be a file name inside ``run_dir``)."""
    path = os.path.join(run_dir, "last.json")
    name = read_json_mapping(path, "checkpoint record", ("weights",))["weights"]
    if not isinstance(name, str) or not name or os.path.basename(name) != name:
        raise CheckpointError(f"checkpoint record {path} names no weights file ({name!r}); restore it or re-train")
    return os.path.join(run_dir, name)
