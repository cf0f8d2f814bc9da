"""Run the classical baselines over the frozen evaluation sets (paper Table "TradMethods").

Each method runs on ``gamma1-clean``, ``gamma1-da``, ``gamma2-clean``,
``gamma2-da`` (:func:`prgflow.data.frozen_set`) through the one evaluation
(:func:`prgflow.evaluation.evaluate.evaluate`), one pair per call with OpenCV
and PyTorch held to one thread, as the paper's single-threaded timings; each
method gets the set's pixels as its kind does everywhere (a classical method the
RGB pair, which it converts to luma).  Errors are :func:`prgflow.metrics.summarize`
of its predictions (NaN = no estimate = failure); ``ms_per_pair`` is the CPU time
of the calling thread per pair (robust on a shared machine), ``ms_wall_per_pair``
the wall-clock time.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field

import numpy as np

from prgflow.baselines import list_baselines
from prgflow.data import frozen_set
from prgflow.data.frozen import DEFAULT_N, DEFAULT_SEED
from prgflow.errors import InputError
from prgflow.evaluation.evaluate import evaluate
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


def run_classical(cfg: ClassicalBenchConfig) -> list[BenchRow]:
    """Every method of ``cfg`` on the clean and DA sets of every gamma: one row each."""
    if cfg.n <= 0:
        raise InputError(f"--n must be positive, got {cfg.n}")
    bad = [g for g in cfg.gammas if g not in GAMMA_NAMES]
    if bad:
        raise InputError(f"unknown gamma {bad}; use {GAMMA_NAMES}")
    from prgflow.estimators.classical import baseline_card
    from prgflow.estimators.registry import create_estimator

    estimators = {m: create_estimator(m) for m in cfg.methods}  # unknown names fail here, before any work
    rows: list[BenchRow] = []
    for gamma in cfg.gammas:
        for da in (False, True):
            fs = frozen_set(f"{gamma}-{'da' if da else 'clean'}", cfg.n, cfg.source, cfg.seed)
            ident = summarize(np.zeros_like(fs.labels), fs.labels, cfg.failure_threshold_px)
            for method, est in estimators.items():
                (r,) = evaluate(est, [fs], one_pair_per_call=True, progress=False, name=method,
                                threshold_px=cfg.failure_threshold_px)
                card = baseline_card(est)
                log.info("%s %s: E_scale %.2f E_trans %.2f fail %.3f, %.2f ms", fs.name, method, r.e_scale, r.e_trans,
                         r.failure_rate, r.ms_per_pair)
                rows.append(
                    BenchRow(
                        method=method,
                        paper_name=card.paper_name,
                        algorithm=card.algorithm,
                        substitute=card.substitute,
                        gamma=gamma,
                        da=da,
                        accuracy=accuracy(r.e_scale, r.e_trans, ident.e_scale, ident.e_trans),
                        ms_per_pair=r.ms_per_pair,
                        ms_wall_per_pair=r.ms_wall_per_pair,
                        **r.summary().as_dict(),
                    )
                )
    return rows
