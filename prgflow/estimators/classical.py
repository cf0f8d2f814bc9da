"""Classical pair estimators (the baselines of :mod:`prgflow.baselines`, PX4Flow) as :class:`PairEstimator`.

The wrapped object keeps its one-pair ``estimate(p1, p2) -> [3]``; this
adapter validates the batch by the one patch rule, converts it to grey uint8
(what every classical method sees) and loops.  NaN rows = no estimate.
"""

from __future__ import annotations

import numpy as np

from prgflow.baselines.base import Baseline, BaselineCard
from prgflow.estimators.patches import flat_pair, grey_uint8
from prgflow.estimators.protocol import EstimatorCard


class ClassicalEstimator:
    """A one-pair classical estimator (``inner.estimate(g1, g2) -> [3]`` on grey uint8), batched."""

    batched_inner = False  # inner takes one pair per call

    def __init__(self, inner: object, card: EstimatorCard) -> None:
        self.inner = inner
        self.card = card
        self.name = card.name

    def estimate(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        a, b = flat_pair(p1, p2)
        g1, g2 = grey_uint8(a), grey_uint8(b)
        out = np.stack([np.asarray(self.inner.estimate(x, y), np.float64).reshape(3) for x, y in zip(g1, g2)])
        out[~np.isfinite(out).all(axis=1)] = np.nan  # partly finite rows are no estimate either
        return out

    def __repr__(self) -> str:
        return f"ClassicalEstimator({self.name!r})"


def baseline_estimator(name: str) -> ClassicalEstimator:
    """A registered classical baseline (:data:`prgflow.baselines.BASELINES`)."""
    from prgflow.baselines import BASELINES

    base = BASELINES.get(name)()
    c = base.card
    what = c.algorithm + (f" (stands in for {c.paper_name}: {c.substitute})" if c.substitute else "")
    blank = "finite" if name == "identity" else "nan"  # the identity always answers 0
    return ClassicalEstimator(base, EstimatorCard(name, "classical", what, parts=(name,), blank=blank))


def px4flow_estimator() -> ClassicalEstimator:
    """The PX4Flow-style SAD block matcher (:mod:`prgflow.odometry.px4flow`): translation only."""
    from prgflow.odometry.px4flow import PX4FlowMatcher

    m = PX4FlowMatcher()
    c = m.config
    card = EstimatorCard("px4flow", "classical",
                         f"PX4Flow SAD block matching ({c.blocks} x {c.blocks} blocks of {c.tile} px, binned x{c.binning}, "
                         f"radius {c.radius}), median of block flows; translation only",
                         parts=("px4flow",), resolution=128 // c.binning, estimates_zoom=False)
    return ClassicalEstimator(m, card)


class PairBaseline(Baseline):
    """Any :class:`PairEstimator` behind the one-pair :class:`~prgflow.baselines.Baseline` interface
    (``estimate(p1, p2) -> [3]``, a ``BaselineCard``), so that networks and ``NAME+lk`` share the
    classical tables (:func:`prgflow.estimators.one_pair_estimator`)."""

    def __init__(self, estimator) -> None:
        self.estimator = estimator
        self.card = BaselineCard(estimator.name, "", estimator.card.description)

    def estimate(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        """As :meth:`Baseline.estimate`; an estimator that uses colour (``card.grey`` False) gets the patches as
        given, the others their grey version."""
        if self.estimator.card.grey:
            return super().estimate(p1, p2)
        out = np.asarray(self.estimator.estimate(np.asarray(p1)[None], np.asarray(p2)[None]), np.float64).reshape(3)
        return out if np.isfinite(out).all() else np.full(3, np.nan)

    def estimate_grey(self, g1: np.ndarray, g2: np.ndarray) -> np.ndarray:
        return np.asarray(self.estimator.estimate(g1[None], g2[None]), np.float64).reshape(3)


def baseline_card(estimator) -> BaselineCard:
    """The paper-table card of any :class:`PairEstimator`: a classical baseline's own (its row of the paper's
    TradMethods table), else its name and description (as :class:`PairBaseline` gives it)."""
    card = getattr(getattr(estimator, "inner", None), "card", None)
    return card if isinstance(card, BaselineCard) else BaselineCard(estimator.name, "", estimator.card.description)
