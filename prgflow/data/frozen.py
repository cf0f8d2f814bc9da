"""Frozen evaluation sets: recreated bit-for-bit from a seed.

Four standard sets, ``gamma1-clean``, ``gamma1-da``, ``gamma2-clean``,
``gamma2-da`` (and, on request, ``flight-clean`` / ``flight-da``: the motion
of simulated flights, translation as gamma1 but almost no zoom), each of ``n``
pairs cut from the *test* split of the embedded corpus (or any other source
spec).  Pair ``i`` of a set uses its own generator
``default_rng([seed, gamma_id, i])`` and image ``i mod n_images``, so a set is
the same on every machine and any prefix of it is a valid smaller set.  The DA
set of a gamma shares crops and labels with its clean set (the augmentation
draws from ``default_rng([seed, gamma_id, i, 1])``): the two differ only by the
photometric perturbation.

Labels are drawn uniformly in ``+-gamma`` by Latin-hypercube sampling (each
parameter's range cut into ``n`` equal strata, one label per stratum, strata
shuffled independently per parameter): still uniform, but the identity
predictor's median error then sits within a few hundredths of a pixel of its
expectation instead of +-0.7 px at n = 1000.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from prgflow.data.augment import AugmentConfig
from prgflow.data.pairs import GAMMAS, PairConfig, sample_pair, to_grey
from prgflow.data.sources import build_source
from prgflow.errors import DataError, InputError

DEFAULT_SEED = 2020  # the paper's year; any fixed number would do
DEFAULT_N = 1000
# a set is held in memory (two 128 x 128 patches a pair, ~32 KB grey, ~100 KB RGB): 50,000 pairs are 1.6-5 GB
MAX_N = 50_000
SET_NAMES = ("gamma1-clean", "gamma1-da", "gamma2-clean", "gamma2-da")  # the paper's four: the benchmark
# sets beyond the paper, evaluated on request: flight-like motion (almost no zoom, see GAMMAS["flight"])
EXTRA_SET_NAMES = ("flight-clean", "flight-da")
ALL_SET_NAMES = SET_NAMES + EXTRA_SET_NAMES
# each gamma's seed stream; fixed numbers, so adding a gamma never changes another's sets
GAMMA_IDS = {"gamma1": 0, "gamma2": 1, "flight": 2}


@dataclass(frozen=True)
class FrozenSet:
    """``p1``, ``p2``: ``[N, 128, 128, 3]`` uint8 RGB; ``labels``: ``[N, 3]`` = s, tx, ty."""

    name: str
    gamma: str
    da: bool
    p1: np.ndarray
    p2: np.ndarray
    labels: np.ndarray
    source: str
    seed: int
    # the source images the pairs were cut from (file names, or SOURCE[i] for generated images);
    # pair i comes from image_names[i % len(image_names)]
    image_names: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.labels)

    @property
    def image_index(self) -> np.ndarray:
        """``[N]`` int: which of ``image_names`` each pair was cut from."""
        return np.arange(len(self.labels)) % max(len(self.image_names), 1)

    def inputs(self, grey: bool) -> tuple[np.ndarray, np.ndarray]:
        """The patches as the network sees them (grey ``[N,128,128,1]`` or RGB)."""
        if grey:
            return to_grey(self.p1), to_grey(self.p2)
        return self.p1, self.p2


def parse_set_name(name: str) -> tuple[str, bool]:
    gamma, _, kind = name.partition("-")
    if gamma not in GAMMA_IDS or kind not in ("clean", "da"):
        raise InputError(f"unknown frozen set {name!r}; use one of {ALL_SET_NAMES}")
    return gamma, kind == "da"


def latin_hypercube_labels(gamma: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``[n, len(gamma)]`` labels, uniform in ``+-gamma``, one per stratum and parameter."""
    cols = []
    for g in gamma:
        z = (rng.permutation(n) + rng.uniform(size=n)) / n
        cols.append(g * (2 * z - 1))
    return np.stack(cols, axis=1)


def image_label(src, index: int) -> str:
    """A readable name for image ``index`` of a source: its file name, else ``SOURCE[index]``."""
    parts = getattr(src, "parts", None)
    if parts is not None:  # a mixture: index i is part i % n_parts's image (i // n_parts) (prgflow.data.sources)
        part = parts[index % len(parts)]
        return image_label(part, (index // len(parts)) % len(part))
    paths = getattr(src, "paths", None)
    if paths is not None:
        return os.path.basename(paths[index])
    return f"{src.name}[{index}]"


@lru_cache(maxsize=16)
def frozen_set(
    name: str, n: int = DEFAULT_N, source: str = "embedded:test", seed: int = DEFAULT_SEED, da_strength: float = 1.0
) -> FrozenSet:
    """Build (or fetch from the in-process cache) one frozen evaluation set."""
    gamma, da = parse_set_name(name)
    if n <= 0:
        raise InputError(f"a frozen set needs at least one pair, not n={n}")
    if n > MAX_N:
        raise InputError(f"a frozen set of n={n} pairs would not fit in memory; give at most {MAX_N} "
                         f"(the published figures use {DEFAULT_N})")
    src = build_source(source)
    images, names = [], []
    for i in range(len(src)) if len(src) < 1000 else range(min(64, n)):
        img = src.load(i)
        if img is not None:
            images.append(img)
            names.append(image_label(src, i))
    if not images:
        raise DataError(f"no readable image in {source}")
    cfg = PairConfig(gamma=GAMMAS[gamma], da=AugmentConfig(strength=da_strength) if da else None)
    gamma_id = GAMMA_IDS[gamma]
    labels = latin_hypercube_labels(np.asarray(GAMMAS[gamma]), n, np.random.default_rng([seed, gamma_id]))
    p1s, p2s, hs = [], [], []
    for i in range(n):
        rng = np.random.default_rng([seed, gamma_id, i])
        da_rng = np.random.default_rng([seed, gamma_id, i, 1])
        p1, p2, h = sample_pair(images[i % len(images)], rng, cfg, da_rng=da_rng, h=labels[i])
        p1s.append(p1)
        p2s.append(p2)
        hs.append(h)
    arr = lambda xs: np.stack(xs)  # noqa: E731
    out = FrozenSet(name, gamma, da, arr(p1s), arr(p2s), arr(hs), source, seed, tuple(names))
    for a in (out.p1, out.p2, out.labels):
        a.setflags(write=False)
    return out


def standard_sets(n: int = DEFAULT_N, source: str = "embedded:test", seed: int = DEFAULT_SEED) -> list[FrozenSet]:
    return [frozen_set(name, n, source, seed) for name in SET_NAMES]
