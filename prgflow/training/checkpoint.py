"""Checkpoints: weights as safetensors, optimiser state apart, JSON as the commit point.

A checkpoint at step N is ``ckpt-N.safetensors`` + ``ckpt-N.optim.pt`` (+
``ckpt-N.ema.safetensors``, the weight average, when training keeps one) +
``last.json`` (written last, atomically, naming them).  A crash at any moment
leaves the previous checkpoint intact, so ``--resume`` loses at most one
checkpoint interval.  Nothing is unpickled: weights are safetensors and the
optimiser state loads with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import glob
import json
import os

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from prgflow.errors import CheckpointError
from prgflow.io_utils import atomic_path, write_json_atomic


def save_weights(model: torch.nn.Module, path: str, metadata: dict | None = None) -> None:
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    with atomic_path(path) as tmp:
        save_file(state, tmp, metadata={k: str(v) for k, v in (metadata or {}).items()})


def load_weights(model: torch.nn.Module, path: str) -> None:
    if not os.path.isfile(path):
        raise CheckpointError(f"weights file not found: {path}")
    try:
        state = load_file(path)
    except (SafetensorError, OSError, ValueError) as err:
        raise CheckpointError(f"{path} is not a readable safetensors file ({err}); re-download or re-train it") from None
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


def save_checkpoint(
    out_dir: str, step: int, model, optimizer, scheduler, state: dict, keep: int = 2, average=None
) -> None:
    """Write checkpoint ``step``; ``average``: the weight-averaged model, saved beside it when given."""
    os.makedirs(out_dir, exist_ok=True)
    weights = f"ckpt-{step:08d}.safetensors"
    optim = f"ckpt-{step:08d}.optim.pt"
    save_weights(model, os.path.join(out_dir, weights))
    names = {"weights": weights, "optim": optim}
    if average is not None:
        names["ema"] = f"ckpt-{step:08d}.ema.safetensors"
        save_weights(average, os.path.join(out_dir, names["ema"]))
    with atomic_path(os.path.join(out_dir, optim)) as tmp:
        torch.save({"optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict()}, tmp)
    write_json_atomic(os.path.join(out_dir, "last.json"), {**state, "step": step, **names})
    ckpts = sorted(glob.glob(os.path.join(out_dir, "ckpt-" + "[0-9]" * 8 + ".safetensors")))
    for old in ckpts[:-keep]:
        for p in (old, old.replace(".safetensors", ".optim.pt"), old.replace(".safetensors", ".ema.safetensors")):
            if os.path.exists(p):
                os.unlink(p)


def read_last(out_dir: str) -> dict | None:
    path = os.path.join(out_dir, "last.json")
    if not os.path.isfile(path):
        return None
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except (json.JSONDecodeError, OSError) as err:
        raise CheckpointError(f"{path} is corrupt ({err}); delete it to start over or restore it") from None


def load_checkpoint(out_dir: str, model, optimizer, scheduler, average=None) -> dict:
    """Restore the last checkpoint into ``model``, ``optimizer``, ``scheduler`` (and ``average``, the
    weight-averaged model: from its saved copy, or from the live weights when the run kept none)."""
    state = read_last(out_dir)
    if state is None:
        raise CheckpointError(f"no checkpoint to resume in {out_dir} (no last.json)")
    load_weights(model, os.path.join(out_dir, state["weights"]))
    optim_path = os.path.join(out_dir, state["optim"])
    try:
        blob = torch.load(optim_path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - torch raises many kinds here
        raise CheckpointError(f"optimiser state {optim_path} is unreadable ({err})") from None
    optimizer.load_state_dict(blob["optimizer"])
    scheduler.load_state_dict(blob["scheduler"])
    if average is not None:
        if state.get("ema"):
            load_weights(average, os.path.join(out_dir, state["ema"]))
        else:
            average.load_state_dict(model.state_dict())
    return state
