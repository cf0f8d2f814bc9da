"""What every pair estimator is: a name, a card saying what runs, and a batched ``estimate``.

Convention (:mod:`prgflow.geometry.warps`, :mod:`prgflow.data.pairs`):
``estimate(p1, p2)`` takes two batches of 128 x 128 patches (as
:func:`prgflow.estimators.patches.as_patch_batch`: ``[N, 128, 128]`` or
``[N, 128, 128, 1|3]``, uint8 / uint16 / float in [0, 1]; one pair without a
batch axis counts as ``N = 1``) and returns float64 ``[N, 3]`` labels
``h = [s, tx, ty]`` mapping P1 to P2 (content of P1 at patch pixel ``x1``
appears in P2 at ``(1 + s)(x1 - c) + c + 150 [tx, ty]``, ``c`` the patch
centre).  A row of NaN means "no estimate" for that pair; bad *input* (shape,
dtype, range) is an :class:`~prgflow.errors.InputError`, never a NaN row.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

KINDS = ("classical", "network", "cascade", "refined", "runtime", "oracle")


@dataclass(frozen=True)
class EstimatorCard:
    """What runs for a name: its kind, the pieces inside, and what input it sees.

    ``blank``: what the estimator returns on a textureless pair, ``"nan"`` (no
    estimate) or ``"finite"`` (a network always answers; its score says how
    far to trust it).  ``needs``: keyword arguments :func:`create_estimator`
    must be given (``("log",)`` for the oracle).  ``requires``: optional
    packages (:mod:`prgflow.optional`) without which it cannot be built.
    """

    name: str
    kind: str  # one of KINDS
    description: str  # what runs, in words
    parts: tuple[str, ...] = ()  # the inner pieces, outermost first (e.g. ("resnet4-t2s2-large", "lucas-kanade"))
    patch_px: int = 128  # input patch side
    resolution: int = 128  # the side the estimator works at (64 for the -half networks)
    grey: bool = True  # True: RGB input is converted to ITU-R 601 luma first
    estimates_zoom: bool = True  # False: s is always 0 (translation only)
    trained: bool = True  # False: an architecture with seeded random weights (arch:...)
    presmooth: bool = False  # True: noisy pairs are blurred before the network (its own, or a +lk's start)
    blank: str = "nan"  # "nan" | "finite": the answer on a textureless pair
    needs: tuple[str, ...] = ()
    requires: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"card kind {self.kind!r} is not one of {KINDS}")
        if self.blank not in ("nan", "finite"):
            raise ValueError(f"card blank {self.blank!r} is not 'nan' or 'finite'")


@runtime_checkable
class PairEstimator(Protocol):
    """``estimate(p1, p2) -> [N, 3]`` on batches of patches; NaN rows = no estimate (see module docstring).

    Optional: ``estimate_with_score(p1, p2) -> (h [N, 3], score [N])``, a
    per-pair score where higher is better (its meaning is on the estimator).
    """

    name: str
    card: EstimatorCard

    def estimate(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray: ...
