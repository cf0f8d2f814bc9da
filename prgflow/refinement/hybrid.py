"""Deep-initialised refinement: a network's estimate as the start of IC Lucas-Kanade.

PRGFlow's future work ("a combination of classical and deep learning methods
would yield better explainability and performance").  Per pair:

1. the inner estimator (a network, batched) gives ``h0``;
2. :func:`prgflow.refinement.lucas_kanade.refine` polishes it, coarse to fine;
   when ``h0`` already aligns the patches (its own ZNCC at least
   ``fine_start_zncc``), on the finest ``fine_levels`` pyramid levels only (the
   coarse levels cannot improve a start that is inside the fine basin, cost as
   many iterations as the rest, and on weak texture can pull it into a wrong
   zoom), and through the whole pyramid only if that does not align;
3. if the aligned patches correlate less than ``accept_zncc`` (a start
   outside the basin: the zero-mean normalised cross-correlation of a correct
   alignment is close to 1 and of a wrong one far below it), the global search
   of :mod:`prgflow.refinement.search` (the ZNCC over every shift, for a grid of
   zooms spanning gamma2) gives ``search.starts`` more starts, each polished
   the same way, then any ``restarts`` (classical baselines) and
   ``zoom_starts``; the alignment with the highest ZNCC wins;
4. a refinement that diverged (non-finite, too little overlap, zoom out of
   range) or ended with a lower ZNCC than its own start keeps the start: the
   result is never worse, by the ZNCC, than the best start.

A noisy pair (the paper's DA, not a flight frame) is aligned on its non-local-means denoised patches
(:mod:`prgflow.refinement.denoise`); the ZNCC it reports is that of the patches as given.

The patches are aligned on ``align_channel``: ``value``, the HSV value
``max(R, G, B)``, which a hue rotation and a saturation change leave as it is
(the paper's DA rotates each image's hue by up to half the circle, which
reorders the grey levels of coloured regions: luma-based alignment fails
there), or ``luma`` (ITU-R 601, what the networks see). A grey patch is its own
value. The inner estimator always gets its own input, luma for a grey network.

Each estimate comes with its ZNCC, which :mod:`prgflow.refinement.confidence`
turns into a calibrated quality score.

Convention: labels ``h = [s, tx, ty]`` as :mod:`prgflow.data.pairs` (P1 -> P2).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from prgflow.baselines import BASELINES
from prgflow.baselines.base import as_grey_patch
from prgflow.errors import InputError
from prgflow.refinement.denoise import Denoising, denoise_pairs
from prgflow.refinement.lucas_kanade import LKConfig, LKResult, _Prepared, _refine_prepared, _score_prepared
from prgflow.refinement.search import SearchConfig, search_starts

REFINE_SUFFIX = "+lk"


@dataclass(frozen=True)
class HybridConfig:
    lk: LKConfig = field(default_factory=lambda: LKConfig(levels=4, iterations=(40, 30, 20, 10)))
    accept_zncc: float = 0.9  # below this after refining h0, try the search's starts, then the restarts
    # the global ZNCC search over zooms and shifts (None = off)
    search: SearchConfig | None = field(default_factory=SearchConfig)
    restarts: tuple[str, ...] = ()  # classical baselines that give extra starting points (e.g. "fft", "identity")
    zoom_starts: tuple[float, ...] = ()  # then h0's shift with these zooms (s), e.g. (-0.2, -0.1, 0.1, 0.2)
    align_channel: str = "value"  # what LK, the search and the ZNCC see: "value" = max(R, G, B), or "luma"
    # a start whose own ZNCC is at least this is inside the basin of the finest ``fine_levels`` levels: refine
    # there only (the coarse levels would not move it); the full pyramid runs only if that does not reach
    # ``accept_zncc``.  > 1 = always the full pyramid
    fine_start_zncc: float = 0.95
    fine_levels: int = 2
    # noisy pairs are aligned on their non-local-means denoised patches (prgflow.refinement.denoise; None = never);
    # the ZNCC an estimate reports is always that of the patches as given
    denoise: Denoising | None = field(default_factory=Denoising)


@dataclass(frozen=True)
class HybridEstimate:
    h: np.ndarray  # [N, 3] labels (NaN only where the inner estimator gave none and no start aligned)
    zncc: np.ndarray  # [N] ZNCC of the patches aligned by h, on the alignment channel (NaN = no estimate)
    source: np.ndarray  # [N] object: which start won ("inner", "search", a restart name; "-unrefined" = kept as given)


class RefinedEstimator:
    """Wraps anything with ``estimate(p1, p2)`` on batches ``[N, H, W, C]`` (``batched=True``) or single pairs."""

    def __init__(self, inner: object, name: str, batched: bool, config: HybridConfig = HybridConfig()) -> None:
        self.inner = inner
        self.name = name
        self.batched = batched
        self.config = config
        self._restarts = [(r, BASELINES.get(r)()) for r in config.restarts]  # classical baselines only

    def _inner_estimates(self, g1: np.ndarray, g2: np.ndarray) -> np.ndarray:
        if self.batched:
            return np.asarray(self.inner.estimate(g1[..., None], g2[..., None]), float).reshape(len(g1), 3)
        return np.stack([np.asarray(self.inner.estimate(a, b), float).reshape(3) for a, b in zip(g1, g2)])

    def estimate_with_score(self, p1: np.ndarray, p2: np.ndarray) -> HybridEstimate:
        """Batched: ``p1``, ``p2`` ``[N, H, W]``, ``[N, H, W, 1|3]`` (or one pair ``[H, W(, C)]``)."""
        g1, g2 = _grey_batch(p1, "P1"), _grey_batch(p2, "P2")
        if g1.shape != g2.shape:
            raise InputError(f"P1 {g1.shape} and P2 {g2.shape} must have the same shape")
        v1, v2 = alignment_patches(p1, p2, self.config.align_channel, (g1, g2))
        h0 = self._inner_estimates(g1, g2)
        cfg = self.config
        w1, w2, denoised = denoise_pairs(v1, v2, cfg.denoise) if cfg.denoise is not None else (v1, v2, None)
        out = np.full((len(g1), 3), np.nan)
        zn = np.full(len(g1), np.nan)
        src = np.empty(len(g1), dtype=object)
        for k in range(len(g1)):
            out[k], zn[k], src[k] = self._refine_one(w1[k], w2[k], h0[k], cfg)
            if denoised is not None and denoised[k] and np.isfinite(out[k]).all():
                zn[k] = _score_prepared(_Prepared(v1[k], v2[k], cfg.lk.blur_sigma), out[k])[0]  # as given
        return HybridEstimate(out, zn, src)

    def _refine_one(self, a: np.ndarray, b: np.ndarray, h0: np.ndarray, cfg: HybridConfig) -> tuple[np.ndarray, float, str]:
        best_h, best_z, best_src = np.full(3, np.nan), -np.inf, "none"
        pp = _Prepared(a, b, cfg.lk.blur_sigma)  # smoothed once, pyramid levels shared by every start
        if np.isfinite(h0).all():
            best_h, best_z, best_src = _polish(pp, h0, cfg, "inner")
        if best_z < cfg.accept_zncc:
            for name, start, polish in self._starts(pp, a, b, h0, cfg):
                if not np.isfinite(start).all():
                    continue
                if polish:
                    h, z, src = _polish(pp, start, cfg, name)
                else:
                    r = _refine_prepared(pp, start, cfg.lk)
                    h, z, src = (r.h, r.zncc, name) if r.ok else (start, -np.inf, name)
                if z > best_z:
                    best_h, best_z, best_src = h, z, src
                if best_z >= cfg.accept_zncc:
                    break
        return best_h, (best_z if np.isfinite(best_z) else np.nan), best_src

    def _starts(self, pp: _Prepared, a: np.ndarray, b: np.ndarray, h0: np.ndarray, cfg: HybridConfig):
        """Extra starting labels ``(name, h, polish)``, lazily (each only if the previous ones did not align)."""
        if cfg.search is not None:
            lev = pp.level(cfg.search.level)
            for st in search_starts(lev.T, lev.I, lev.c, lev.f, cfg.search):
                yield "search", st.h, True
        for name, base in self._restarts:
            yield name, base.estimate(a, b), False
        shift = h0[1:3] if np.isfinite(h0).all() else np.zeros(2)
        for s in cfg.zoom_starts:
            yield f"zoom{s:+.2f}", np.array([s, shift[0], shift[1]]), False

    def estimate(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        """``[N, 3]`` labels for batches, ``[3]`` for one pair (``[H, W]`` or ``[H, W, 1|3]``)."""
        arr = np.asarray(p1)
        single = arr.ndim == 2 or (arr.ndim == 3 and arr.shape[-1] in (1, 3))
        res = self.estimate_with_score(p1, p2)
        return res.h[0] if single else res.h


def _polish(pp: _Prepared, h: np.ndarray, cfg: HybridConfig, name: str) -> tuple[np.ndarray, float, str]:
    """``(label, ZNCC, source)``: ``h`` refined by :func:`_refine_from`, or ``h`` itself (``name-unrefined``) when
    the refinement diverged or did not raise the ZNCC."""
    z0, _ = _score_prepared(pp, h)
    z0 = z0 if np.isfinite(z0) else -np.inf
    r = _refine_from(pp, h, z0, cfg)
    if r.ok and r.zncc > z0:
        return r.h, r.zncc, name
    return h, z0, f"{name}-unrefined"


def _refine_from(pp: _Prepared, h0: np.ndarray, z0: float, cfg: HybridConfig) -> LKResult:
    """Refine ``h0`` (whose ZNCC is ``z0``): on the finest levels only when ``z0`` says it is already close, else
    (or when that does not align) through the whole pyramid."""
    lk = cfg.lk
    if z0 >= cfg.fine_start_zncc and 0 < cfg.fine_levels < lk.levels:
        iters = tuple(lk.iterations) + (lk.iterations[-1],) * max(0, lk.levels - len(lk.iterations))
        fine = _refine_prepared(pp, h0, replace(lk, levels=cfg.fine_levels, iterations=iters[lk.levels - cfg.fine_levels:]))
        if fine.ok and fine.zncc >= cfg.accept_zncc:
            return fine
    return _refine_prepared(pp, h0, lk)


ALIGN_CHANNELS = ("value", "luma")


def alignment_patches(p1: np.ndarray, p2: np.ndarray, channel: str,
                      grey: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The ``[N, H, W]`` uint8 patches the refinement aligns: ``value`` = ``max(R, G, B)`` of RGB input, ``luma``
    = the grey patches (``grey``, when already converted); a grey patch is both."""
    if channel not in ALIGN_CHANNELS:
        raise InputError(f"unknown alignment channel {channel!r}; use one of {', '.join(ALIGN_CHANNELS)}")
    g1, g2 = grey if grey is not None else (_grey_batch(p1, "P1"), _grey_batch(p2, "P2"))
    if channel == "luma":
        return g1, g2
    return _value_batch(p1, g1), _value_batch(p2, g2)


def estimate_confidence(h: np.ndarray, p1: np.ndarray, p2: np.ndarray, config: "HybridConfig | None" = None,
                        grey: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """The calibrated confidence ``[N]`` of any estimates ``h`` ``[N, 3]`` of the pairs ``p1, p2`` (uint8 patches).

    The same score as the refined estimator's (:mod:`prgflow.refinement.confidence`): the ZNCC of the
    patches aligned by ``h``, on ``config``'s alignment channel, mapped to ``P(good)`` and multiplied by
    the pair's certifiability; exactly 0 where ``h`` is no estimate (a NaN row).
    """
    from prgflow.refinement.confidence import certifiability_batch, confidence_from_zncc, load_calibration
    from prgflow.refinement.lucas_kanade import alignment_score

    cfg = config or HybridConfig()
    h = np.asarray(h, dtype=np.float64).reshape(-1, 3)
    v1, v2 = alignment_patches(p1, p2, cfg.align_channel, grey)
    zncc = np.array([alignment_score(x, y, hk)[0] if np.isfinite(hk).all() else np.nan for x, y, hk in zip(v1, v2, h)])
    cal = load_calibration()
    return confidence_from_zncc(zncc, cal, certifiability_batch(v1, v2, np.nan_to_num(h), cal))


def _value_batch(p: np.ndarray, grey: np.ndarray) -> np.ndarray:
    """``max(R, G, B)`` as uint8 for RGB patches (validated as their grey version was), else the grey patches."""
    p = np.asarray(p)
    if p.shape[-1:] != (3,) or p.ndim not in (3, 4):
        return grey
    rgb = p.reshape(-1, *p.shape[-3:])
    if rgb.dtype == np.uint8:
        return np.ascontiguousarray(rgb.max(axis=-1))
    # float in [0, 1] or [0, 255], read per patch as as_grey_patch reads it (already validated there)
    return np.stack([np.clip(np.round(x.max(axis=-1) * (255.0 if x.max() <= 1.0 else 1.0)), 0, 255).astype(np.uint8)
                     for x in rgb])


def _grey_batch(p: np.ndarray, which: str) -> np.ndarray:
    p = np.asarray(p)
    if p.ndim == 2 or (p.ndim == 3 and p.shape[-1] in (1, 3)):
        return as_grey_patch(p, which)[None]
    if p.ndim == 3:
        return np.stack([as_grey_patch(x, which) for x in p])
    if p.ndim == 4:
        return np.stack([as_grey_patch(x, which) for x in p])
    raise InputError(f"{which} must be [H, W], [H, W, C], [N, H, W] or [N, H, W, C], got shape {p.shape}")


def describe_channel(config: HybridConfig) -> str:
    return "max(R, G, B) (hue-invariant)" if config.align_channel == "value" else "luma"


def describe_rescue(config: HybridConfig) -> str:
    """What runs when the start does not align: the global search and any restarts, in words."""
    parts = []
    if config.search is not None:
        sc = config.search
        parts.append(f"the best {sc.starts} starts of a global ZNCC search (zooms {sc.zoom_min:g}-{sc.zoom_max:g}, "
                     f"every shift, pyramid level {sc.level})")
    if config.restarts:
        parts.append("restarts from " + ", ".join(config.restarts))
    if config.zoom_starts:
        parts.append("zoom starts " + ", ".join(f"{z:+g}" for z in config.zoom_starts))
    return "; ".join(parts) if parts else "no restarts"


def describe_denoising(config: HybridConfig) -> str:
    d = config.denoise
    if d is None:
        return "patches as given"
    return f"pairs noisier than {d.start:g} grey levels denoised first (non-local means, h = {d.strength:g} x noise)"
