"""The public inference API.

    >>> from prgflow import Estimator
    >>> est = Estimator.from_pretrained("resnet4-t2s2-large")
    >>> h = est.estimate(p1, p2)          # [..., 3] = s, tx, ty

Convention (prgflow.geometry.warps): ``h`` maps the first patch to the second:
content of ``p1`` at normalised ``x`` appears in ``p2`` at ``H(h) x``; ``tx > 0``
means it moved right, ``s > 0`` that it grew.  ``tx, ty`` are in the paper's
units, normalised to the 300 px training crop: a shift of ``t`` moves the
content of a 128 x 128 patch by ``150 t`` pixels (``Estimator.to_pixels``).

Shipped weights live inside the installed package (``prgflow/pretrained/``) and
are never downloaded; a local run folder or ``.safetensors`` file works too.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

import numpy as np
import torch

from prgflow.errors import CheckpointError, InputError
# the one patch rule lives in prgflow.estimators.patches; PATCH_RULE and as_patch_batch stay importable from here
from prgflow.estimators.patches import PATCH_RULE, as_patch_batch, match_channels  # noqa: F401
from prgflow.estimators.patches import check_pair as _checked_pair
from prgflow.estimators.patches import grey_uint8 as _grey_uint8
from prgflow.estimators.patches import patch_values as _patch_values  # noqa: F401
from prgflow.metrics import to_pixels
from prgflow.models import ModelSpec, create_model_from_spec
from prgflow.models.budget import Widths
from prgflow.io_utils import read_json_mapping
from prgflow.models.weights import last_weights, load_weights
from prgflow.shipped import MODEL_KEYS, PRETRAINED_DIR, list_shipped  # noqa: F401 - PRETRAINED_DIR stays importable here

CONFIG_KEYS = MODEL_KEYS  # what a model's config.json must name


def _read_config(path: str) -> dict:
    return read_json_mapping(path, "model config", CONFIG_KEYS)


def spec_from_config(cfg: dict, where: str = "config.json") -> ModelSpec:
    """Model spec from a training ``config.json`` (optionally with solved widths); CheckpointError if malformed."""
    if not isinstance(cfg, dict):
        raise CheckpointError(f"{where} must hold a JSON object, got {type(cfg).__name__}")
    missing = [k for k in CONFIG_KEYS if k not in cfg]
    if missing:
        raise CheckpointError(f"{where} lacks {', '.join(repr(k) for k in missing)}; restore it or re-train")
    w = cfg.get("widths")
    try:
        return ModelSpec(
            arch=cfg["arch"],
            size=cfg["size"],
            warps=cfg["warps"],
            in_channels=1 if cfg.get("grey", True) else 3,
            inverse_compositional=cfg.get("inverse_compositional", True),
            widths=Widths(**w) if w else None,
            resolution=int(cfg.get("resolution", 128)),
        )
    except (TypeError, ValueError) as err:
        raise CheckpointError(f"{where} has a malformed field ({err}); restore it or re-train") from None


def _resolve(name_or_path: str) -> tuple[str, dict, str]:
    """-> (weights path, config dict, display name)."""
    is_name = os.sep not in name_or_path and not name_or_path.startswith(".")
    if is_name and os.path.isdir(os.path.join(PRETRAINED_DIR, name_or_path)):
        d = os.path.join(PRETRAINED_DIR, name_or_path)
        return os.path.join(d, "model.safetensors"), _read_config(os.path.join(d, "config.json")), name_or_path
    if os.path.isdir(name_or_path):
        d = name_or_path
        for cand in ("model.safetensors", "best.safetensors"):
            if os.path.isfile(os.path.join(d, cand)):
                return os.path.join(d, cand), _read_config(os.path.join(d, "config.json")), os.path.basename(d.rstrip("/"))
        last = os.path.join(d, "last.json")
        if os.path.isfile(last):
            return last_weights(d), _read_config(os.path.join(d, "config.json")), d
        raise CheckpointError(f"{d} holds no model.safetensors, best.safetensors or last.json")
    if name_or_path.endswith(".safetensors"):
        if not os.path.isfile(name_or_path):
            raise CheckpointError(f"weights file not found: {name_or_path}")
        cfg_path = os.path.join(os.path.dirname(os.path.abspath(name_or_path)), "config.json")
        if not os.path.isfile(cfg_path):
            raise CheckpointError(f"{name_or_path} needs its config.json beside it (arch, size, warps, grey)")
        return name_or_path, _read_config(cfg_path), os.path.basename(name_or_path)
    known = ", ".join(p["name"] for p in Estimator.list_pretrained()) or "none installed"
    if os.path.isfile(name_or_path):
        raise CheckpointError(f"{name_or_path} is not a model: give a shipped name ({known}), a run folder or a "
                              ".safetensors file with its config.json beside it")
    raise CheckpointError(f"no pretrained model or path {name_or_path!r}; shipped models: {known}")


def resolve_device(device: "str | torch.device | None") -> torch.device:
    """``None`` / ``"auto"`` -> CUDA when available, else CPU; else the named device, checked to exist here.

    Accepted: ``cpu``, ``cuda``, ``cuda:N`` (N below the number of GPUs) and
    ``mps`` where this PyTorch build and machine have them.  Anything else is an
    :class:`InputError` that names the value and lists what is available.
    """
    if device is None or (isinstance(device, str) and device.strip().lower() in ("", "auto")):
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    available = _available_devices()
    try:
        dev = torch.device(device.strip().lower() if isinstance(device, str) else device)
    except (RuntimeError, TypeError, ValueError):
        raise InputError(f"device {device!r} is not a device name; available here: {', '.join(available)}") from None
    if dev.type == "cpu":
        return dev
    if dev.type == "cuda" and torch.cuda.is_available() and (dev.index is None or dev.index < torch.cuda.device_count()):
        return dev
    if dev.type == "mps" and _mps_available():
        return dev
    raise InputError(f"device {device!r} is not available in this PyTorch build / on this machine; available: {', '.join(available)}")


def _mps_available() -> bool:
    mps = getattr(torch.backends, "mps", None)
    return bool(mps is not None and mps.is_available())


def _available_devices() -> list[str]:
    out = ["cpu"]
    if torch.cuda.is_available():
        out += ["cuda"] + [f"cuda:{i}" for i in range(torch.cuda.device_count())]
    if _mps_available():
        out.append("mps")
    return out


@dataclass
class Estimator:
    model: torch.nn.Module
    spec: ModelSpec
    name: str
    device: torch.device
    meta: dict

    @classmethod
    def from_pretrained(cls, name_or_path: str, device: "str | torch.device | None" = None) -> "Estimator":
        """Load a shipped model (by name), a run folder or a ``.safetensors`` file; ``device`` as :func:`resolve_device`."""
        if not isinstance(name_or_path, (str, os.PathLike)) or not str(name_or_path):
            raise CheckpointError(f"model must be a shipped model name or a path, got {name_or_path!r}")
        dev = resolve_device(device)  # checked before any file is read
        weights, cfg, name = _resolve(os.fspath(name_or_path))
        spec = spec_from_config(cfg, f"the config.json of {name_or_path}")
        try:
            model = create_model_from_spec(spec)
        except (KeyError, ValueError, TypeError) as err:
            raise CheckpointError(f"the config.json of {name_or_path} describes no buildable model ({err}); "
                                  "check arch/size/warps") from None
        load_weights(model, weights)
        model.eval().to(dev)
        return cls(model, spec, name, dev, cfg)

    @staticmethod
    def list_pretrained() -> list[dict]:
        """The shipped models: name, architecture, size, warps, training steps and their eval numbers
        (:func:`prgflow.shipped.list_shipped`)."""
        return list_shipped()

    @property
    def grey(self) -> bool:
        return self.spec.in_channels == 1

    @torch.no_grad()
    def estimate(self, p1: np.ndarray, p2: np.ndarray, batch_size: int = 256) -> np.ndarray:
        """Pseudo-similarity ``[..., 3]`` (s, tx, ty) from patch ``p1`` to patch ``p2`` (patches as :func:`as_patch_batch`)."""
        a, b = _checked_pair(p1, p2)
        if isinstance(batch_size, bool) or not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
            raise InputError(f"batch_size must be a positive integer, got {batch_size!r}")
        lead = a.shape[:-3]
        a = a.reshape(-1, *a.shape[-3:])
        b = b.reshape(-1, *b.shape[-3:])
        a, b = self._match_channels(a), self._match_channels(b)
        outs = []
        for i in range(0, len(a), batch_size):
            x = np.concatenate([a[i : i + batch_size], b[i : i + batch_size]], axis=-1)
            xt = torch.from_numpy(x).permute(0, 3, 1, 2).contiguous().to(self.device)
            outs.append(self.model(xt)[-1][:, :3].double().cpu().numpy())
        return np.concatenate(outs, axis=0).reshape(*lead, 3)

    def estimate_with_confidence(self, p1: np.ndarray, p2: np.ndarray, refine: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """``(h [N, 3], confidence [N])`` for patches as :func:`as_patch_batch` (one pair gives ``[1, 3]``, ``[1]``).

        ``refine=True`` polishes the network's estimate with Lucas-Kanade
        (:class:`prgflow.refinement.RefinedEstimator`); the confidence is the
        calibrated probability that ``E_scale + E_trans`` is at most a few paper
        px (:mod:`prgflow.refinement.confidence`), times the pair's
        certifiability (below 0.5 when the patches lack the texture that could
        confirm the estimate, a ramp or a flat wall, or when the alignment
        score itself peaks more than 2 paper px away); 0 where there is no
        estimate.
        """
        from prgflow.refinement import RefinedEstimator, load_calibration
        from prgflow.refinement.confidence import certifiability_batch, confidence_from_zncc
        from prgflow.refinement.hybrid import HybridConfig, alignment_patches, estimate_confidence

        a, b = _checked_pair(p1, p2)
        a, b = a.reshape(-1, *a.shape[-3:]), b.reshape(-1, *b.shape[-3:])
        u1, u2 = (np.round(x * 255.0).astype(np.uint8) for x in (a, b))
        g1, g2 = _grey_uint8(a), _grey_uint8(b)
        cfg = HybridConfig()
        if not refine:
            h = self.estimate(a, b).reshape(-1, 3)  # the network's own input path (float luma)
            return h, estimate_confidence(h, u1, u2, cfg, (g1, g2))
        res = RefinedEstimator(self, self.name + "+lk", batched=True, config=cfg).estimate_with_score(u1, u2)
        v1, v2 = alignment_patches(u1, u2, cfg.align_channel, (g1, g2))  # what the refinement and the score see
        cal = load_calibration()
        return res.h, confidence_from_zncc(res.zncc, cal, certifiability_batch(v1, v2, res.h, cal))

    def _match_channels(self, x: np.ndarray) -> np.ndarray:
        return match_channels(x, self.grey)  # ITU-R 601 luma, as in training

    @staticmethod
    def to_pixels(h: np.ndarray, patch_scale: float = 1.0) -> np.ndarray:
        """``[..., 3]`` -> ``[..., 3]``: zoom factor minus one, and the content shift in pixels
        (:func:`prgflow.metrics.to_pixels`)."""
        return to_pixels(h, patch_scale)
