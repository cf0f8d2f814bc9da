"""A coarse-to-fine cascade of networks, ``FINE~COARSE[~COARSE ...][@RUNTIME]``, as a :class:`PairEstimator`.

Why: a network trained on gamma1 motion is sharp inside that range but cannot follow content that left its 128 px
patch under gamma2 motion; a network trained on gamma2 follows it, coarsely (median errors of 4-8 paper px).  The
cascade keeps the fine network where it aligns and, elsewhere, lets each coarse network bring the pair inside the
fine network's range first (docs/robustness.md measures it).  Per pair:

1. ``h = FINE(p1, p2)`` and its score ``z``: the ZNCC of the grey patches aligned by ``h``
   (:func:`prgflow.refinement.lucas_kanade.alignment_score`, 1 px pre-blur);
2. where ``z < gate_zncc`` (default 0.9, the refinement's acceptance ZNCC), for each COARSE network ``c``:
   ``h_c = c(p1, p2)``; ``p2`` resampled by ``h_c`` (:func:`undo_warp`); ``h_f = FINE(p1, undone p2)``; the
   candidate ``H(h_c) @ H(h_f)`` (:meth:`~prgflow.geometry.warps.WarpFamily.compose`: ``h_f`` first);
3. each pair keeps the candidate of the highest ZNCC, its own fine estimate unless a cascade beats it.

No iteration and no Lucas-Kanade: every estimate is a network's; the ZNCC only chooses between them.
Labels as :mod:`prgflow.estimators.protocol` (``h`` maps P1 to P2).  Every member sees its own input path (luma
for a grey network, its noise-adaptive pre-smoothing); ``@RUNTIME`` applies to every member.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prgflow.estimators.patches import flat_pair, grey_uint8
from prgflow.estimators.protocol import EstimatorCard

CASCADE_SEP = "~"
SHIFT_PX = 150.0  # one unit of t, in patch pixels (t is normalised to the 300 px crop: PROTOCOL.md)


@dataclass(frozen=True)
class CascadeConfig:
    gate_zncc: float = 0.9  # the fine estimate's ZNCC below which the coarse networks are tried (> 1: always)


def undo_warp(p2: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``p2`` resampled so that ``out(x) = p2(H(h) x)``: content that ``h`` moved is brought back.

    ``p2``: ``[N, S, S]`` or ``[N, S, S, C]`` uint8 patches; ``h``: ``[N, 3]`` labels.  In patch pixels ``x``
    (centre ``c = (S - 1) / 2``) ``H(h) x = (1 + s)(x - c) + c + 150 t``.  Outside the patch the border is
    mirrored (``BORDER_REFLECT_101``), so the fine network never sees a black frame it was not trained on.
    A NaN label leaves its patch unchanged.
    """
    import cv2

    out = p2.copy()
    side = p2.shape[1]
    c = (side - 1) / 2.0
    for i, (s, tx, ty) in enumerate(np.asarray(h, np.float64)):
        if not np.isfinite((s, tx, ty)).all():
            continue
        m = np.array([[1 + s, 0.0, c - (1 + s) * c + SHIFT_PX * tx], [0.0, 1 + s, c - (1 + s) * c + SHIFT_PX * ty]])
        warped = cv2.warpAffine(p2[i], m, (side, side), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                borderMode=cv2.BORDER_REFLECT_101)
        out[i] = warped.reshape(p2[i].shape)
    return out


def alignment_zncc(g1: np.ndarray, g2: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``[N]`` ZNCC of grey ``[N, S, S]`` uint8 patches aligned by ``h`` ``[N, 3]``; -inf where it is undefined."""
    from prgflow.refinement.lucas_kanade import alignment_score

    z = np.array([alignment_score(a, b, row, 1.0)[0] for a, b, row in zip(g1, g2, np.asarray(h, np.float64))])
    return np.where(np.isfinite(z), z, -np.inf)


class CascadeEstimator:
    """``estimate`` = the cascade's labels (module docstring); ``estimate_with_score`` adds its confidence.

    ``fine``, ``coarse``: :class:`PairEstimator` networks (kind ``network`` or ``runtime``).
    """

    batched_inner = True

    def __init__(self, fine, coarse: tuple, card: EstimatorCard, config: CascadeConfig = CascadeConfig()) -> None:
        self.fine, self.coarse, self.config = fine, tuple(coarse), config
        self.card, self.name = card, card.name

    def estimate_with_sources(self, p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(h [N, 3], source [N])``: the labels and which member's cascade gave each (0 = the fine network
        alone, ``k`` = coarse network ``k`` then the fine one)."""
        a, b = flat_pair(p1, p2)
        u1, u2 = (np.round(x * 255.0).astype(np.uint8) for x in (a, b))
        if u1.shape[-1] == 1:
            u1, u2 = u1[..., 0], u2[..., 0]
        g1, g2 = grey_uint8(a), grey_uint8(b)
        h = np.asarray(self.fine.estimate(u1, u2), np.float64).reshape(len(u1), 3)
        z = alignment_zncc(g1, g2, h)
        source = np.zeros(len(h), np.int64)
        todo = np.flatnonzero(~(z >= self.config.gate_zncc))
        if len(todo) and self.coarse:
            from prgflow.geometry.warps import get_warp

            family = get_warp("pseudo_similarity")
            for k, net in enumerate(self.coarse, start=1):
                hc = np.asarray(net.estimate(u1[todo], u2[todo]), np.float64).reshape(len(todo), 3)
                hf = np.asarray(self.fine.estimate(u1[todo], undo_warp(u2[todo], hc)), np.float64).reshape(len(todo), 3)
                cand = np.asarray(family.compose(hc, hf), np.float64)
                zc = alignment_zncc(g1[todo], g2[todo], cand)
                better = zc > z[todo]
                h[todo[better]], z[todo[better]], source[todo[better]] = cand[better], zc[better], k
        return h, source

    def estimate(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        return self.estimate_with_sources(p1, p2)[0]

    def estimate_with_score(self, p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(h [N, 3], confidence [N])``: the calibrated confidence of the estimate
        (:func:`prgflow.estimators.refined.confidence_of_estimate`)."""
        from prgflow.estimators.refined import confidence_of_estimate

        h = self.estimate(p1, p2)
        return h, confidence_of_estimate(h, p1, p2)

    def __repr__(self) -> str:
        return f"CascadeEstimator({self.name!r})"


def cascade_card(name: str, fine: EstimatorCard, coarse: tuple, config: CascadeConfig) -> EstimatorCard:
    what = (f"cascade: {fine.description}; where its ZNCC is below {config.gate_zncc}, each of "
            + "; ".join(c.description for c in coarse)
            + " first, then the fine network on the resampled pair; the highest ZNCC wins")
    requires = tuple(dict.fromkeys(r for c in (fine, *coarse) for r in c.requires))
    return EstimatorCard(name, "cascade", what, parts=(*fine.parts, *(p for c in coarse for p in c.parts)),
                         resolution=fine.resolution, grey=fine.grey, trained=all(c.trained for c in (fine, *coarse)),
                         presmooth=fine.presmooth, blank="finite", requires=requires)
