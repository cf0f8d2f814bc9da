"""Run the classical baselines over the frozen evaluation sets (paper Table "TradMethods").

Each baseline sees the grey patches of ``gamma1-clean``, ``gamma1-da``,
``gamma2-clean``, ``gamma2-da`` (:func:`prgflow.data.frozen_set`); errors are
:func:`prgflow.metrics.summarize` of its predictions (NaN = no estimate =
failure).  Time per pair of ``estimate`` alone (grey conversion of the set
excluded), with OpenCV and PyTorch held to one thread, as the paper's
single-threaded timings: ``ms_per_pair`` is the CPU time of the calling thread
(robust on a shared machine), ``ms_wall_per_pair`` the wall-clock time.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass, field

import cv2
import numpy as np
import torch

from prgflow.baselines import get_baseline, list_baselines
from prgflow.data import frozen_set
from prgflow.data.frozen import DEFAULT_N, DEFAULT_SEED
from prgflow.errors import InputError
from prgflow.metrics import FAILURE_THRESHOLD_PX, accuracy, summarize

log = logging.getLogger(__name__)

GAMMA_NAMES = ("gamma1", "gamma2")


@dataclass(frozen=True)
class ClassicalBenchConfig:
    methods: tuple[str, ...] = field(default_factory=lambda: tuple(list_baselines()))
    gammas: tuple[str, ...] = GAMMA_NAMES
    n: int = DEFAULT_N
    source: str = "embedded:test"
    seed: int = DEFAULT_SEED
    failure_threshold_px: float = FAILURE_THRESHOLD_PX


@dataclass(frozen=True)
class BenchRow:
    """One method on one frozen set; errors in paper px (medians unless named)."""

    method: str
    paper_name: str
    algorithm: str
    substitute: str
    gamma: str
    da: bool
    n: int
    e_scale: float
    e_trans: float
    e_trans_true_px: float
    e_scale_mean: float
    e_trans_mean: float
    e_scale_p90: float
    e_trans_p90: float
    failure_rate: float
    failure_threshold_px: float
    no_estimate_rate: float
    accuracy: float  # paper Eq. (Acc) against the identity errors of the same set
    ms_per_pair: float  # CPU time of the (only) thread
    ms_wall_per_pair: float

    def as_dict(self) -> dict:
        return asdict(self)


class _SingleThreaded:
    """Hold OpenCV and PyTorch to one thread, restoring the previous settings."""

    def __enter__(self) -> None:
        self._cv, self._torch = cv2.getNumThreads(), torch.get_num_threads()
        cv2.setNumThreads(1)
        torch.set_num_threads(1)

    def __exit__(self, *exc: object) -> None:
        cv2.setNumThreads(self._cv)
        torch.set_num_threads(self._torch)


def predict_set(method: str, p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Predictions ``[N, 3]`` of one baseline, its CPU and wall milliseconds per pair."""
    baseline = get_baseline(method)
    out = np.empty((len(p1), 3))
    with _SingleThreaded():
        start, start_cpu = time.perf_counter(), time.thread_time()
        for i in range(len(p1)):
            out[i] = baseline.estimate(p1[i], p2[i])
        cpu, wall = time.thread_time() - start_cpu, time.perf_counter() - start
    return out, 1e3 * cpu / max(len(p1), 1), 1e3 * wall / max(len(p1), 1)


def run_classical(cfg: ClassicalBenchConfig) -> list[BenchRow]:
    """Every method of ``cfg`` on the clean and DA sets of every gamma: one row each."""
    if cfg.n <= 0:
        raise InputError(f"--n must be positive, got {cfg.n}")
    bad = [g for g in cfg.gammas if g not in GAMMA_NAMES]
    if bad:
        raise InputError(f"unknown gamma {bad}; use {GAMMA_NAMES}")
    cards = {m: get_baseline(m).card for m in cfg.methods}  # unknown names fail here, before any work
    rows: list[BenchRow] = []
    for gamma in cfg.gammas:
        for da in (False, True):
            fs = frozen_set(f"{gamma}-{'da' if da else 'clean'}", cfg.n, cfg.source, cfg.seed)
            p1, p2 = fs.p1, fs.p2  # RGB: each method converts as it does everywhere (luma; a refinement max(R, G, B))
            ident = summarize(np.zeros_like(fs.labels), fs.labels, cfg.failure_threshold_px)
            for method in cfg.methods:
                pred, ms, ms_wall = predict_set(method, p1, p2)
                s = summarize(pred, fs.labels, cfg.failure_threshold_px)
                card = cards[method]
                log.info("%s %s: E_scale %.2f E_trans %.2f fail %.3f, %.2f ms", fs.name, method, s.e_scale, s.e_trans, s.failure_rate, ms)
                rows.append(
                    BenchRow(
                        method=method,
                        paper_name=card.paper_name,
                        algorithm=card.algorithm,
                        substitute=card.substitute,
                        gamma=gamma,
                        da=da,
                        accuracy=accuracy(s.e_scale, s.e_trans, ident.e_scale, ident.e_trans),
                        ms_per_pair=ms,
                        ms_wall_per_pair=ms_wall,
                        **s.as_dict(),
                    )
                )
    return rows
