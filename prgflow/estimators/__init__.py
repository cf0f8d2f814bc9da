"""Anything that estimates the warp between two patches: one protocol, one patch rule, one registry.

    >>> from prgflow.estimators import create_estimator, list_estimators
    >>> est = create_estimator("resnet4-t2s2-large+lk")
    >>> h = est.estimate(p1, p2)          # [N, 3] = s, tx, ty; NaN rows = no estimate
    >>> est.card.kind, est.card.parts     # ("refined", ("resnet4-t2s2-T2S2-large", "lucas-kanade"))

- :mod:`~prgflow.estimators.protocol`: :class:`PairEstimator`, :class:`EstimatorCard`;
- :mod:`~prgflow.estimators.patches`: the patch validator (:func:`as_patch_batch`);
- :mod:`~prgflow.estimators.registry`: the name grammar, :func:`create_estimator`, :func:`list_estimators`;
- adapters around the existing implementations: :mod:`~prgflow.estimators.classical`
  (baselines, PX4Flow), :mod:`~prgflow.estimators.network` (:class:`prgflow.estimator.Estimator`),
  :mod:`~prgflow.estimators.refined` (Lucas-Kanade), :mod:`~prgflow.estimators.runtime`
  (deploy runners), :mod:`~prgflow.estimators.oracle`.
"""

from prgflow.estimators.patches import PATCH_RULE, as_patch_batch
from prgflow.estimators.protocol import KINDS, EstimatorCard, PairEstimator
from prgflow.estimators.registry import UnknownEstimatorError, create_estimator, list_estimators, one_pair_estimator

__all__ = ["KINDS", "PATCH_RULE", "EstimatorCard", "PairEstimator", "UnknownEstimatorError", "as_patch_batch",
           "create_estimator", "list_estimators", "one_pair_estimator"]
