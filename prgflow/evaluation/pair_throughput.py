"""Throughput of the training pair stream (:class:`prgflow.data.stream.PairStream`).

Measured in the calling process on one core (OpenCV and PyTorch held to one
thread, no DataLoader workers): pairs per second for grey and RGB pairs, with
and without DA.  The first batch (which fills the image bank) is not timed.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import cv2
import torch

from prgflow.data.stream import PairStream, StreamConfig
from prgflow.errors import InputError


@dataclass(frozen=True)
class ThroughputConfig:
    source: str = StreamConfig.source
    seconds: float = 2.0  # timed per variant
    batch_size: int = 64
    refresh_every: int = StreamConfig.refresh_every
    seed: int = 0


@dataclass(frozen=True)
class ThroughputRow:
    grey: bool
    da: bool
    pairs: int
    seconds: float
    pairs_per_s: float
    source: str
    refresh_every: int

    def as_dict(self) -> dict:
        return asdict(self)


def measure_stream(grey: bool, da: bool, cfg: ThroughputConfig) -> ThroughputRow:
    if cfg.seconds <= 0 or cfg.batch_size <= 0:
        raise InputError(f"seconds and batch size must be positive, got {cfg.seconds}, {cfg.batch_size}")
    stream = PairStream(
        StreamConfig(
            source=cfg.source,
            grey=grey,
            da_strength=1.0 if da else 0.0,
            batch_size=cfg.batch_size,
            refresh_every=cfg.refresh_every,
            seed=cfg.seed,
        )
    )
    old = cv2.getNumThreads(), torch.get_num_threads()
    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    try:
        it = iter(stream)
        next(it)  # fill the bank
        pairs, start = 0, time.perf_counter()
        while time.perf_counter() - start < cfg.seconds:
            x, _h = next(it)
            pairs += x.shape[0]
        elapsed = time.perf_counter() - start
    finally:
        cv2.setNumThreads(old[0])
        torch.set_num_threads(old[1])
    return ThroughputRow(grey, da, pairs, elapsed, pairs / elapsed, cfg.source, cfg.refresh_every)


def measure_all(cfg: ThroughputConfig) -> list[ThroughputRow]:
    """Grey/RGB x clean/DA, in that order."""
    return [measure_stream(grey, da, cfg) for grey in (True, False) for da in (False, True)]
