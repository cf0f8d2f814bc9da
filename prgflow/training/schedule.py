"""Learning-rate schedules as pure functions of the step (LambdaLR factors)."""

from __future__ import annotations

import math
from typing import Callable

from prgflow.registry import Registry

SCHEDULES: Registry[Callable[[int, int, int, float], float]] = Registry("lr schedule")


@SCHEDULES.register("constant")
def constant(step: int, total: int, warmup: int, min_ratio: float) -> float:
    return min(1.0, (step + 1) / warmup) if warmup else 1.0


@SCHEDULES.register("cosine")
def cosine(step: int, total: int, warmup: int, min_ratio: float) -> float:
    if warmup and step < warmup:
        return (step + 1) / warmup
    t = min(1.0, (step - warmup) / max(1, total - warmup))
    return min_ratio + (1 - min_ratio) * 0.5 * (1 + math.cos(math.pi * t))


@SCHEDULES.register("onecycle")
def onecycle(step: int, total: int, warmup: int, min_ratio: float) -> float:
    return cosine(step, total, warmup or max(1, total // 10), min_ratio)
