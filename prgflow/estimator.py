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

from prgflow.data.pairs import PATCH_SIZE
from prgflow.errors import CheckpointError, InputError
from prgflow.metrics import TRUE_TRANS_PX
from prgflow.models import ModelSpec, create_model_from_spec
from prgflow.models.budget import Widths
from prgflow.training.checkpoint import load_weights

PRETRAINED_DIR = os.path.join(os.path.dirname(__file__), "pretrained")


def _read_json(path: str) -> dict:
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except (OSError, json.JSONDecodeError) as err:
        raise CheckpointError(f"cannot read {path}: {err}") from None


def spec_from_config(cfg: dict) -> ModelSpec:
    """Model spec from a training ``config.json`` (optionally with solved widths)."""
    w = cfg.get("widths")
    return ModelSpec(
        arch=cfg["arch"],
        size=cfg["size"],
        warps=cfg["warps"],
        in_channels=1 if cfg.get("grey", True) else 3,
        inverse_compositional=cfg.get("inverse_compositional", True),
        widths=Widths(**w) if w else None,
        resolution=int(cfg.get("resolution", 128)),
    )


def _resolve(name_or_path: str) -> tuple[str, dict, str]:
    """-> (weights path, config dict, display name)."""
    is_name = os.sep not in name_or_path and not name_or_path.startswith(".")
    if is_name and os.path.isdir(os.path.join(PRETRAINED_DIR, name_or_path)):
        d = os.path.join(PRETRAINED_DIR, name_or_path)
        return os.path.join(d, "model.safetensors"), _read_json(os.path.join(d, "config.json")), name_or_path
    if os.path.isdir(name_or_path):
        d = name_or_path
        for cand in ("model.safetensors", "best.safetensors"):
            if os.path.isfile(os.path.join(d, cand)):
                return os.path.join(d, cand), _read_json(os.path.join(d, "config.json")), os.path.basename(d.rstrip("/"))
        last = os.path.join(d, "last.json")
        if os.path.isfile(last):
            return os.path.join(d, _read_json(last)["weights"]), _read_json(os.path.join(d, "config.json")), d
        raise CheckpointError(f"{d} holds no model.safetensors, best.safetensors or last.json")
    if name_or_path.endswith(".safetensors"):
        if not os.path.isfile(name_or_path):
            raise CheckpointError(f"weights file not found: {name_or_path}")
        cfg_path = os.path.join(os.path.dirname(os.path.abspath(name_or_path)), "config.json")
        if not os.path.isfile(cfg_path):
            raise CheckpointError(f"{name_or_path} needs its config.json beside it (arch, size, warps, grey)")
        return name_or_path, _read_json(cfg_path), os.path.basename(name_or_path)
    known = ", ".join(p["name"] for p in Estimator.list_pretrained()) or "none installed"
    raise CheckpointError(f"no pretrained model or path {name_or_path!r}; shipped models: {known}")


def as_patch_batch(p: np.ndarray, what: str) -> np.ndarray:
    """``[..., 128, 128]`` or ``[..., 128, 128, C]`` (C in 1, 3) of any dtype -> float32 in [0, 1], channels last."""
    a = np.asarray(p)
    if a.ndim >= 2 and a.shape[-2:] == (PATCH_SIZE, PATCH_SIZE):
        a = a[..., None]
    if a.ndim < 3 or a.shape[-3:-1] != (PATCH_SIZE, PATCH_SIZE) or a.shape[-1] not in (1, 3):
        raise InputError(
            f"{what} must be 128 x 128 patches shaped [..., 128, 128] or [..., 128, 128, 1|3], got {a.shape}; "
            "for larger images use Estimator.estimate_images"
        )
    if a.dtype == np.uint8:
        out = a.astype(np.float32) / 255.0
    elif a.dtype == np.uint16:
        out = a.astype(np.float32) / 65535.0
    elif np.issubdtype(a.dtype, np.floating):
        if not np.all(np.isfinite(a)):
            raise InputError(f"{what} contains NaN or inf")
        out = a.astype(np.float32)
        if out.max(initial=0.0) > 1.0:
            out = out / 255.0
    else:
        raise InputError(f"{what} has dtype {a.dtype}; give uint8, uint16 or float patches")
    return out


@dataclass
class Estimator:
    model: torch.nn.Module
    spec: ModelSpec
    name: str
    device: torch.device
    meta: dict

    @classmethod
    def from_pretrained(cls, name_or_path: str, device: str | None = None) -> "Estimator":
        weights, cfg, name = _resolve(name_or_path)
        spec = spec_from_config(cfg)
        dev = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
        model = create_model_from_spec(spec)
        load_weights(model, weights)
        model.eval().to(dev)
        return cls(model, spec, name, dev, cfg)

    @staticmethod
    def list_pretrained() -> list[dict]:
        """The shipped models: name, architecture, size, warps, training steps and their eval numbers."""
        out = []
        if not os.path.isdir(PRETRAINED_DIR):
            return out
        for name in sorted(os.listdir(PRETRAINED_DIR)):
            d = os.path.join(PRETRAINED_DIR, name)
            if not os.path.isfile(os.path.join(d, "model.safetensors")):
                continue
            cfg = _read_json(os.path.join(d, "config.json"))
            ev = _read_json(os.path.join(d, "eval.json")) if os.path.isfile(os.path.join(d, "eval.json")) else []
            out.append({"name": name, "arch": cfg["arch"], "size": cfg["size"], "warps": cfg["warps"],
                        "resolution": int(cfg.get("resolution", 128)), "grey": cfg.get("grey", True),
                        "gamma": cfg.get("gamma"), "trained_steps": cfg.get("trained_steps"),
                        "warm_start_steps": cfg.get("warm_start_steps", 0), "eval": ev})
        return out

    @property
    def grey(self) -> bool:
        return self.spec.in_channels == 1

    @torch.no_grad()
    def estimate(self, p1: np.ndarray, p2: np.ndarray, batch_size: int = 256) -> np.ndarray:
        """Pseudo-similarity ``[..., 3]`` (s, tx, ty) from patch ``p1`` to patch ``p2``."""
        a, b = as_patch_batch(p1, "p1"), as_patch_batch(p2, "p2")
        if a.shape != b.shape:
            raise InputError(f"p1 {a.shape} and p2 {b.shape} must have the same shape")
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
        """``(h [N, 3], confidence [N])`` for batches ``[N, 128, 128, C]`` (or ``([3], [1])`` for one pair).

        ``refine=True`` polishes the network's estimate with Lucas-Kanade
        (:class:`prgflow.refinement.RefinedEstimator`); the confidence is the
        calibrated probability that ``E_scale + E_trans`` is at most a few paper
        px (:mod:`prgflow.refinement.confidence`), 0 where there is no estimate.
        """
        from prgflow.refinement import RefinedEstimator, alignment_score, confidence_from_zncc, load_calibration
        from prgflow.refinement.hybrid import _grey_batch

        g1, g2 = _grey_batch(p1, "p1"), _grey_batch(p2, "p2")
        if refine:
            res = RefinedEstimator(self, self.name + "+lk", batched=True).estimate_with_score(g1, g2)
            h, zncc = res.h, res.zncc
        else:
            h = self.estimate(p1, p2).reshape(-1, 3)  # the network's own input path (float luma)
            zncc = np.array([alignment_score(a, b, hk)[0] for a, b, hk in zip(g1, g2, h)])
        return h, confidence_from_zncc(zncc, load_calibration())

    def _match_channels(self, x: np.ndarray) -> np.ndarray:
        if self.grey and x.shape[-1] == 3:  # ITU-R 601 luma, as in training
            return (x @ np.array([0.299, 0.587, 0.114], np.float32))[..., None]
        if not self.grey and x.shape[-1] == 1:
            return np.repeat(x, 3, axis=-1)
        return x

    @staticmethod
    def to_pixels(h: np.ndarray, patch_scale: float = 1.0) -> np.ndarray:
        """``[..., 3]`` -> ``[..., 3]``: zoom factor minus one, and the content shift in pixels.

        ``patch_scale`` = input pixels per patch pixel (1 for a centre crop,
        ``L / 128`` when an ``L`` px square was resized to the patch).
        """
        h = np.asarray(h, dtype=np.float64)
        return np.concatenate([h[..., :1], h[..., 1:3] * TRUE_TRANS_PX * patch_scale], axis=-1)
