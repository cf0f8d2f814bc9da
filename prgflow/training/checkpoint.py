"""Checkpoints: weights as safetensors, optimiser state apart, JSON as the commit point.

A checkpoint at step N is ``ckpt-N.safetensors`` + ``ckpt-N.optim.pt`` (+
``ckpt-N.ema.safetensors``, the weight average, when training keeps one) +
``ckpt-N.json`` (the loop's state at step N and the SHA-256 of each file) +
``last.json`` (the same, written last, atomically: the commit point naming the
newest).  A crash at any moment leaves the previous checkpoint intact, so
``--resume`` loses at most one checkpoint interval.  Nothing is unpickled:
weights are safetensors and the optimiser state loads with
``torch.load(weights_only=True)``.

Resuming takes the newest checkpoint that is intact: when the files of the
newest are damaged (truncated, garbage, another model), the newest older
checkpoint whose files all read back and match their checksums is used instead,
with one warning; none intact is a :class:`CheckpointError`.

JSON is strict (:mod:`prgflow.io_utils`): a best validation error of ``inf``
(none yet) is written as ``null`` and read back as ``inf``.
"""

from __future__ import annotations

import logging
import math
import os
import re

import torch

from prgflow.errors import CheckpointError
from prgflow.io_utils import atomic_path, sha256_file, write_json_atomic
from prgflow.models.weights import (  # noqa: F401 - re-exported: the checkpoint API
    MODEL_KEYS,
    last_weights,
    load_weights,
    read_json_mapping,
    read_model_config,
    read_weights,
    save_weights,
)

log = logging.getLogger(__name__)

_CKPT_FILE = re.compile(r"^ckpt-(\d+)\.(safetensors|optim\.pt|ema\.safetensors|json)$")


def checkpoint_names(step: int, with_average: bool = False) -> dict[str, str]:
    """File names of checkpoint ``step``: ``weights``, ``optim`` (and ``ema``)."""
    names = {"weights": f"ckpt-{step:08d}.safetensors", "optim": f"ckpt-{step:08d}.optim.pt"}
    if with_average:
        names["ema"] = f"ckpt-{step:08d}.ema.safetensors"
    return names


def checkpoint_steps(out_dir: str) -> list[int]:
    """The steps that have any ``ckpt-N.*`` file in ``out_dir``, ascending by number (not by file name)."""
    if not os.path.isdir(out_dir):
        return []
    return sorted({int(m.group(1)) for m in map(_CKPT_FILE.match, os.listdir(out_dir)) if m})


def _files_of_step(out_dir: str, step: int) -> list[str]:
    return [os.path.join(out_dir, n) for n in os.listdir(out_dir)
            if (m := _CKPT_FILE.match(n)) and int(m.group(1)) == step]


def rotate_checkpoints(out_dir: str, current: int, keep: int = 2) -> list[int]:
    """Keep checkpoint ``current`` and the ``keep - 1`` newest before it (by step number); returns the steps deleted.

    The checkpoint just written is never deleted.  Checkpoints past ``current`` belong to a future that
    a resume from an older checkpoint abandoned (the newest was damaged); they go too.
    """
    steps = checkpoint_steps(out_dir)
    older = [s for s in steps if s < current]
    kept = set(older[len(older) - max(keep - 1, 0):]) if keep > 1 else set()
    gone = [s for s in steps if s != current and s not in kept]
    for s in gone:
        for path in _files_of_step(out_dir, s):
            os.unlink(path)
    return gone


def save_checkpoint(
    out_dir: str, step: int, model, optimizer, scheduler, state: dict, keep: int = 2, average=None
) -> None:
    """Write checkpoint ``step``; ``average``: the weight-averaged model, saved beside it when given."""
    os.makedirs(out_dir, exist_ok=True)
    names = checkpoint_names(step, average is not None)
    save_weights(model, os.path.join(out_dir, names["weights"]))
    if average is not None:
        save_weights(average, os.path.join(out_dir, names["ema"]))
    with atomic_path(os.path.join(out_dir, names["optim"])) as tmp:
        torch.save({"optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict()}, tmp)
    digests = {n: sha256_file(os.path.join(out_dir, n)) for n in names.values()}
    record = {**{k: v for k, v in state.items() if k not in ("ema", "sha256")}, "step": step, **names, "sha256": digests}
    write_json_atomic(os.path.join(out_dir, f"ckpt-{step:08d}.json"), record)
    write_json_atomic(os.path.join(out_dir, "last.json"), record)
    rotate_checkpoints(out_dir, step, keep)


def state_from_json(d: dict) -> dict:
    """A saved loop state as the loop uses it: ``best_val`` null (strict JSON's word for inf) -> inf."""
    out = dict(d)
    if out.get("best_val") is None:
        out["best_val"] = math.inf
    return out


def read_last(out_dir: str) -> dict | None:
    """``out_dir/last.json`` (None when there is none); :class:`CheckpointError` when it is corrupt."""
    path = os.path.join(out_dir, "last.json")
    if not os.path.isfile(path):
        return None
    return state_from_json(read_json_mapping(path, "checkpoint record"))


def has_checkpoint(out_dir: str) -> bool:
    """Whether ``out_dir`` holds anything to resume from (a ``last.json`` or a checkpoint file)."""
    return os.path.isfile(os.path.join(out_dir, "last.json")) or bool(checkpoint_steps(out_dir))


def _candidates(out_dir: str) -> tuple[list[tuple[int, dict | None, str]], list[str]]:
    """``([(step, saved state or None, why not), ...] newest first, [problems already found])``."""
    problems: list[str] = []
    try:
        last = read_last(out_dir)
    except CheckpointError as err:
        last, problems = None, [str(err)]
    steps = checkpoint_steps(out_dir)
    out: list[tuple[int, dict | None, str]] = []
    if last is not None:
        step = last.get("step")
        if isinstance(step, int) and not isinstance(step, bool) and step >= 0:
            out.append((step, last, ""))
            steps = [s for s in steps if s < step]  # later files are no part of this run
        else:
            problems.append(f"{os.path.join(out_dir, 'last.json')} has no valid step ({step!r})")
    for s in reversed(steps):
        try:
            saved = state_from_json(read_json_mapping(os.path.join(out_dir, f"ckpt-{s:08d}.json"), "checkpoint record"))
        except CheckpointError as err:
            out.append((s, None, str(err)))
            continue
        out.append((s, saved, "" if saved.get("step") == s else f"ckpt-{s:08d}.json records step {saved.get('step')!r}"))
    return out, problems


def _verified(out_dir: str, state: dict, key: str) -> str:
    name = state.get(key)
    if not isinstance(name, str) or not name or os.path.basename(name) != name:
        raise CheckpointError(f"the checkpoint record names no {key} file ({name!r})")
    path = os.path.join(out_dir, name)
    if not os.path.isfile(path):
        raise CheckpointError(f"{path} is missing")
    digest = (state.get("sha256") or {}).get(name)
    if digest and sha256_file(path) != digest:
        raise CheckpointError(f"{path} is damaged (its SHA-256 is not the one recorded when it was written)")
    return path


def _restore(out_dir: str, state: dict, model, optimizer, scheduler, average=None) -> None:
    """Load one checkpoint's files; :class:`CheckpointError` when any is missing, damaged or mismatched."""
    load_weights(model, _verified(out_dir, state, "weights"))
    optim_path = _verified(out_dir, state, "optim")
    try:
        blob = torch.load(optim_path, map_location="cpu", weights_only=True)
        optimizer.load_state_dict(blob["optimizer"])
        scheduler.load_state_dict(blob["scheduler"])
    except Exception as err:  # noqa: BLE001 - torch raises many kinds on a damaged file
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise CheckpointError(f"optimiser state {optim_path} is unreadable ({reason})") from None
    if average is not None:
        if state.get("ema"):
            load_weights(average, _verified(out_dir, state, "ema"))
        else:
            average.load_state_dict(model.state_dict())


def _short(message: str, out_dir: str) -> str:
    """A problem of one checkpoint, its file named relative to the run folder (the message names the folder)."""
    return message.replace(os.path.join(out_dir, ""), "").split("; restore")[0].split("; re-download")[0]


def load_checkpoint(out_dir: str, model, optimizer, scheduler, average=None) -> dict:
    """Restore the newest intact checkpoint into ``model``, ``optimizer``, ``scheduler`` (and ``average``,
    the weight-averaged model: from its saved copy, or from the live weights when the run kept none);
    returns its saved state.  Falling back past a damaged newest checkpoint logs one warning."""
    candidates, problems = _candidates(out_dir)
    if not candidates and not problems:
        raise CheckpointError(f"no checkpoint to resume in {out_dir} (no last.json, no ckpt-N files)")
    for step, state, why in candidates:
        if state is not None and not why:
            try:
                _restore(out_dir, state, model, optimizer, scheduler, average)
            except CheckpointError as err:
                why = str(err)
        if why:
            problems.append(f"step {step}: {why}")
            continue
        if problems:
            log.warning("%s: the newest checkpoint is unusable (%s); resumed from the newest intact one, step %d",
                        out_dir, _short(problems[0], out_dir), step)
        return state  # type: ignore[return-value]
    shown = "; ".join(_short(p, out_dir) for p in problems[:3]) + ("; ..." if len(problems) > 3 else "")
    raise CheckpointError(f"no intact checkpoint to resume in {out_dir} ({shown}); restore one, "
                          "or start over with --overwrite")
