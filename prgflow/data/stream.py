"""On-the-fly pair stream for training: a PyTorch ``IterableDataset``.

Each worker keeps a bank of decoded images and cuts pairs from them, replacing
one image of the bank every ``refresh_every`` pairs (decoding a JPEG costs far
more than cutting a pair).  Seeds: worker ``w`` of rank ``r`` in epoch ``e``
draws from ``default_rng([seed, r, w, e])``, so runs are reproducible and
workers never repeat one another.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from torch.utils.data import IterableDataset, get_worker_info

from prgflow.data.augment import AugmentConfig
from prgflow.data.pairs import PairConfig, sample_pair, stack_pair, to_grey
from prgflow.data.sources import build_source
from prgflow.errors import DataError


@dataclass
class StreamConfig:
    source: str = "embedded:train+procedural"
    gamma: tuple[float, float, float] = (0.25, 0.20, 0.20)
    da_strength: float = 0.0
    grey: bool = True
    batch_size: int = 32
    seed: int = 0
    bank_size: int = 48
    refresh_every: int = 1024  # pairs; a procedural image costs ~0.1 s to make
    rank: int = 0
    extra: dict = field(default_factory=dict)


def _empty_batch(cfg: StreamConfig) -> tuple[np.ndarray, np.ndarray]:
    return np.empty((cfg.batch_size, 128, 128, 2 if cfg.grey else 6), np.uint8), np.empty((cfg.batch_size, 3), np.float32)


def _stacked_pair(image: np.ndarray, rng: np.random.Generator, pair_cfg: PairConfig, grey: bool):
    """One pair cut from ``image``: ``(stacked [128, 128, 2C] uint8, h)``."""
    p1, p2, h = sample_pair(image, rng, pair_cfg)
    if grey:
        p1, p2 = to_grey(p1), to_grey(p2)
    return stack_pair(p1, p2), h


def _to_tensors(xs: np.ndarray, hs: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    return torch.from_numpy(xs).permute(0, 3, 1, 2).contiguous(), torch.from_numpy(hs)


class PairStream(IterableDataset):
    """Yields batches ``(x, h)``: ``x`` uint8 ``[B, 2C, 128, 128]``, ``h`` float32 ``[B, 3]``."""

    def __init__(self, cfg: StreamConfig, epoch: int = 0) -> None:
        super().__init__()
        self.cfg = cfg
        self.epoch = epoch
        da = AugmentConfig(strength=cfg.da_strength) if cfg.da_strength > 0 else None
        self.pair_cfg = PairConfig(gamma=tuple(cfg.gamma), da=da)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def batches(self, rng: np.random.Generator):
        cfg = self.cfg
        src = build_source(cfg.source)
        bank: list[np.ndarray] = []
        attempts = 0
        target = min(cfg.bank_size, len(src))
        while len(bank) < target:
            img = src.load(int(rng.integers(0, len(src))) if len(src) > target else len(bank) + attempts)
            attempts += 0 if img is not None else 1
            if img is not None:
                bank.append(img)
            if attempts > 100:
                raise DataError(f"more than 100 unreadable images in {cfg.source}; check the folder")
        refreshing = len(src) > len(bank)
        produced = 0
        while True:
            xs, hs = _empty_batch(cfg)
            for b in range(cfg.batch_size):
                xs[b], hs[b] = _stacked_pair(bank[int(rng.integers(0, len(bank)))], rng, self.pair_cfg, cfg.grey)
                produced += 1
                if refreshing and produced % cfg.refresh_every == 0:
                    img = src.load(int(rng.integers(0, len(src))))
                    if img is not None:
                        bank[int(rng.integers(0, len(bank)))] = img
            yield _to_tensors(xs, hs)

    def __iter__(self):
        info = get_worker_info()
        worker = info.id if info is not None else 0
        rng = np.random.default_rng([self.cfg.seed, self.cfg.rank, worker, self.epoch])
        return self.batches(rng)


class StepBatches(torch.utils.data.Dataset):
    """Map-style: item ``step`` is the training batch of that step, a pure function
    of ``(seed, rank, step)``; resuming at step N therefore replays exactly.

    The image bank is rebuilt every ``bank_period`` steps from a generator seeded
    by ``(seed, rank, step // bank_period)``: a worker that jumps to any step
    rebuilds the same bank.
    """

    def __init__(self, cfg: StreamConfig, bank_period: int = 250) -> None:
        self.cfg = cfg
        self.bank_period = bank_period
        da = AugmentConfig(strength=cfg.da_strength) if cfg.da_strength > 0 else None
        self.pair_cfg = PairConfig(gamma=tuple(cfg.gamma), da=da)
        self._src = None
        self._bank_id = -1
        self._bank: list[np.ndarray] = []

    def __len__(self) -> int:
        return 2**31 - 1

    def _ensure_bank(self, step: int) -> None:
        bank_id = step // self.bank_period
        if bank_id == self._bank_id:
            return
        if self._src is None:
            self._src = build_source(self.cfg.source)
        src = self._src
        rng = np.random.default_rng([self.cfg.seed, self.cfg.rank, bank_id, 7])
        n = min(self.cfg.bank_size, len(src))
        idx = np.arange(len(src)) if n == len(src) else rng.choice(len(src), size=n, replace=False)
        bank = [img for img in (src.load(int(i)) for i in idx) if img is not None]
        if not bank:
            raise DataError(f"no readable image in {self.cfg.source}")
        self._bank, self._bank_id = bank, bank_id

    def __getitem__(self, step: int) -> tuple[torch.Tensor, torch.Tensor]:
        self._ensure_bank(step)
        cfg = self.cfg
        rng = np.random.default_rng([cfg.seed, cfg.rank, step])
        xs, hs = _empty_batch(cfg)
        for b in range(cfg.batch_size):
            xs[b], hs[b] = _stacked_pair(self._bank[int(rng.integers(0, len(self._bank)))], rng, self.pair_cfg, cfg.grey)
        return _to_tensors(xs, hs)
