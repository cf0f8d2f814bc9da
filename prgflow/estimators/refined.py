"""Any pair estimator refined by Lucas-Kanade (``NAME+lk``) as a :class:`PairEstimator`.

Wraps :class:`prgflow.refinement.hybrid.RefinedEstimator` unchanged: the
inner estimator gives the start, inverse-compositional Lucas-Kanade polishes
it, a global ZNCC search over zooms and shifts rescues a start outside its basin.
"""

from __future__ import annotations

import numpy as np

from prgflow.estimators.patches import flat_pair, grey_uint8
from prgflow.estimators.protocol import EstimatorCard


class RefinedPairEstimator:
    """``estimate`` = the refined labels; ``estimate_with_score`` = ``(h, calibrated confidence)``."""

    batched_inner = True

    def __init__(self, inner_estimator, card: EstimatorCard, config=None) -> None:
        from prgflow.refinement.hybrid import HybridConfig, RefinedEstimator

        self.base = inner_estimator  # the PairEstimator that gives the start
        self.card = card
        self.name = card.name
        # classical baselines go in as themselves (one pair at a time), anything else (networks with their
        # pre-smoothing, runtimes) as its batched PairEstimator
        if inner_estimator.card.kind == "classical":
            obj, batched = inner_estimator.inner, inner_estimator.batched_inner
        else:
            obj, batched = inner_estimator, True
        self.inner = RefinedEstimator(obj, card.name, batched, config or HybridConfig())

    def estimate_with_zncc(self, p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(h [N, 3], zncc [N], v1, v2)``: the refined labels, the ZNCC of the aligned patches and the patches
        that were aligned (the refinement's alignment channel, uint8 ``[N, 128, 128]``)."""
        from prgflow.refinement.hybrid import alignment_patches

        a, b = flat_pair(p1, p2)
        u1, u2 = (np.round(x * 255.0).astype(np.uint8) for x in (a, b))
        g1, g2 = grey_uint8(a), grey_uint8(b)
        res = self.inner.estimate_with_score(u1, u2)
        v1, v2 = alignment_patches(u1, u2, self.inner.config.align_channel, (g1, g2))
        return res.h, res.zncc, v1, v2

    def estimate_with_score(self, p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(h [N, 3], confidence [N])``: the calibrated confidence of :mod:`prgflow.refinement.confidence`
        (ZNCC -> P(good), times the pair's certifiability: a textureless pair is never trusted)."""
        from prgflow.refinement import load_calibration
        from prgflow.refinement.confidence import certifiability_batch, confidence_from_zncc

        h, zncc, g1, g2 = self.estimate_with_zncc(p1, p2)
        cal = load_calibration()
        return h, confidence_from_zncc(zncc, cal, certifiability_batch(g1, g2, h, cal))

    def estimate(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        return self.estimate_with_zncc(p1, p2)[0]

    def estimate_with_starts(self, p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(h [N, 3], start [N])``: the refined labels (as :meth:`estimate`) and which start won each pair
        (object array: ``"inner"``, ``"search"``, a restart's name; :class:`~prgflow.refinement.hybrid.HybridEstimate`)."""
        a, b = flat_pair(p1, p2)
        u1, u2 = (np.round(x * 255.0).astype(np.uint8) for x in (a, b))
        res = self.inner.estimate_with_score(u1, u2)
        return res.h, res.source

    def __repr__(self) -> str:
        return f"RefinedPairEstimator({self.name!r})"


def refined_card(name: str, inner: EstimatorCard, config) -> EstimatorCard:
    from prgflow.refinement.hybrid import describe_channel, describe_denoising, describe_rescue

    lk = config.lk
    what = (f"{inner.description}; refined by inverse-compositional Lucas-Kanade on the pseudo-similarity "
            f"(pyramid of {lk.levels}, Huber weights, gain/bias projected out) on {describe_channel(config)}, "
            f"{describe_denoising(config)}; "
            f"{describe_rescue(config)} below ZNCC {config.accept_zncc}")
    return EstimatorCard(name, "refined", what, parts=(*inner.parts, "lucas-kanade"), resolution=128, grey=False,
                         trained=inner.trained, presmooth=inner.presmooth, blank=inner.blank, requires=inner.requires)


def confidence_of_estimate(h: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """The calibrated confidence ``[N]`` of any estimator's ``h`` ``[N, 3]`` on patches ``p1, p2`` (as
    :func:`~prgflow.estimators.patches.as_patch_batch`): the refined estimator's score
    (:func:`prgflow.refinement.hybrid.estimate_confidence`); 0 for NaN rows."""
    from prgflow.refinement.hybrid import estimate_confidence

    a, b = flat_pair(p1, p2)
    u1, u2 = (np.round(x * 255.0).astype(np.uint8) for x in (a, b))
    return estimate_confidence(h, u1, u2, grey=(grey_uint8(a), grey_uint8(b)))
