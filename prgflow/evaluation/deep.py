"""Evaluate a network on frozen sets: predictions in batches, metrics per set."""

from __future__ import annotations

import numpy as np
import torch

from prgflow.data.frozen import FrozenSet
from prgflow.evaluation.per_image import set_rows


@torch.no_grad()
def predict_patches(model: torch.nn.Module, p1: np.ndarray, p2: np.ndarray, batch_size: int = 64) -> np.ndarray:
    """``p1``, ``p2``: ``[N, 128, 128, C]`` uint8 -> ``[N, n_out]`` final predictions (float64)."""
    was_training = model.training
    model.eval()
    device = next(model.parameters()).device
    out = []
    try:
        for i in range(0, len(p1), batch_size):
            x = np.concatenate([p1[i : i + batch_size], p2[i : i + batch_size]], axis=-1)
            xt = torch.from_numpy(np.ascontiguousarray(x)).permute(0, 3, 1, 2).float().div_(255.0).to(device)
            out.append(model(xt)[-1].double().cpu().numpy())
    finally:
        model.train(was_training)
    return np.concatenate(out, axis=0)


def evaluate_model(
    model: torch.nn.Module, sets: list[FrozenSet], grey: bool, name: str = "model", per_image: bool = False
) -> list[dict]:
    """One row per set: the paper's columns (medians) plus mean, p90 and failure rate; with ``per_image``,
    each set's row is followed by one row per source image (key ``image``; :mod:`prgflow.evaluation.per_image`)."""
    rows = []
    for fs in sets:
        p1, p2 = fs.inputs(grey)
        rows.extend(set_rows(name, fs, predict_patches(model, p1, p2), per_image))
    return rows
