"""Errors of one frozen set split by the source image each pair was cut from.

A frozen set cuts pair ``i`` from image ``i mod n_images`` (:mod:`prgflow.data.frozen`), so every image
gets the same share of pairs; one hard image (a sky, a flat wall) can then carry most of a set's failures
and move its medians.  Pure: predictions in, rows out.
"""

from __future__ import annotations

import numpy as np

from prgflow.data.frozen import FrozenSet
from prgflow.metrics import summarize


def per_image_rows(pred: np.ndarray, fs: FrozenSet, row: dict) -> list[dict]:
    """One row per source image of ``fs``: ``row``'s keys, ``image`` and that image's error summary.

    ``pred``: ``[N, >=3]`` predictions of the set's pairs, in the set's order.
    """
    if len(pred) != len(fs):
        raise ValueError(f"{len(pred)} predictions for a set of {len(fs)} pairs")
    idx = fs.image_index
    rows = []
    for j, name in enumerate(fs.image_names):
        mask = idx == j
        if mask.any():
            rows.append({**row, "image": name, **summarize(pred[mask, :3], fs.labels[mask]).as_dict()})
    return rows
