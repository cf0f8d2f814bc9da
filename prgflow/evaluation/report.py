"""Evaluate a named/pathed model on the frozen sets and format the rows."""

from __future__ import annotations

import numpy as np

from prgflow.data.frozen import DEFAULT_N, SET_NAMES, frozen_set
from prgflow.evaluation.deep import evaluate_model


def evaluate_named_model(
    model: str, sets=SET_NAMES, n: int = DEFAULT_N, source: str = "embedded:test", per_image: bool = False
) -> list[dict]:
    """Rows per frozen set (and, with ``per_image``, per source image of each set: rows with an ``image`` key)
    for any estimator name of :func:`prgflow.estimators.create_estimator`: a network evaluates in batches,
    ``NAME+lk`` refined by Lucas-Kanade (:mod:`prgflow.refinement`) as :func:`evaluate_refined`, a classical
    baseline (:mod:`prgflow.baselines`) as :func:`evaluate_baseline`, ``NET@RUNTIME`` through its runner."""
    from prgflow.estimators.registry import create_estimator

    est = create_estimator(model)
    kind = est.card.kind
    if kind == "classical":
        return evaluate_baseline(model, sets, n, source, per_image)
    if kind == "refined":
        return _evaluate_refined_estimator(est.inner, sets, n, source, per_image)
    frozen = [frozen_set(s, n, source) for s in sets]
    if kind == "runtime":
        return _evaluate_pair_estimator(est, frozen, per_image)
    net = est.inner  # prgflow.estimator.Estimator
    rows = evaluate_model(net.model, frozen, net.grey, name=net.name, per_image=per_image)
    for r in rows:
        r.update(arch=net.spec.arch, size=net.spec.size, warps=net.spec.warps)
    return rows


def _evaluate_pair_estimator(est, frozen: list, per_image: bool, batch: int = 64) -> list[dict]:
    """Any :class:`~prgflow.estimators.PairEstimator` on the frozen sets, in batches of ``batch`` pairs."""
    from prgflow.evaluation.per_image import set_rows

    rows = []
    for fs in frozen:
        p1, p2 = fs.inputs(est.card.grey)
        pred = np.concatenate([est.estimate(p1[lo : lo + batch], p2[lo : lo + batch]) for lo in range(0, len(fs), batch)])
        rows.extend(set_rows(est.name, fs, pred, per_image))
    return rows


def evaluate_baseline(
    method: str, sets=SET_NAMES, n: int = DEFAULT_N, source: str = "embedded:test", per_image: bool = False
) -> list[dict]:
    """A classical baseline on the frozen sets, one pair at a time on one thread; rows add ms per pair (CPU)."""
    from prgflow.evaluation.classical import predict_set
    from prgflow.evaluation.per_image import set_rows

    rows = []
    for name in sets:
        fs = frozen_set(name, n, source)
        g1, g2 = fs.inputs(True)
        pred, ms, _wall = predict_set(method, g1, g2)
        rows.extend(set_rows(method, fs, pred, per_image, ms_per_pair=ms))
    return rows


def evaluate_refined(
    inner: str, sets=SET_NAMES, n: int = DEFAULT_N, source: str = "embedded:test", per_image: bool = False
) -> list[dict]:
    """The refined estimator on the frozen sets; rows add ms per pair and which start won how often."""
    from prgflow.estimators.registry import REFINE_SUFFIX, create_estimator

    return _evaluate_refined_estimator(create_estimator(inner + REFINE_SUFFIX).inner, sets, n, source, per_image)


def _evaluate_refined_estimator(refined, sets, n: int, source: str, per_image: bool) -> list[dict]:
    """``refined`` a :class:`prgflow.refinement.RefinedEstimator`, 64 pairs per call."""
    import time

    from prgflow.evaluation.per_image import set_rows
    from tqdm import tqdm

    rows = []
    for name in sets:
        fs = frozen_set(name, n, source)
        g1, g2 = fs.p1, fs.p2  # the inner network converts to luma; the refinement aligns on its own channel
        t0 = time.perf_counter()
        preds, starts = [], []
        for lo in tqdm(range(0, len(fs), 64), desc=f"{refined.name} {name}", unit="batch", leave=False):
            res = refined.estimate_with_score(g1[lo : lo + 64], g2[lo : lo + 64])
            preds.append(res.h)
            starts.extend(res.source.tolist())
        ms = 1000 * (time.perf_counter() - t0) / len(fs)
        won = {k: starts.count(k) / len(starts) for k in sorted(set(starts))}
        rows.extend(set_rows(refined.name, fs, np.concatenate(preds), per_image, ms_per_pair=ms, start_share=won))
    return rows


def format_eval_table(rows: list[dict]) -> str:
    """The rows as a text table; rows with an ``image`` key (per source image) get an image column."""
    width = max([len(r.get("image", "")) for r in rows] + [0])
    image_col = f" {'image':{width}s}" if width else ""
    head = (f"{'model':28s} {'set':13s}{image_col} {'n':>5s} {'E_scale':>7s} {'E_trans':>7s} {'(true px)':>9s} "
            f"{'mean_s':>7s} {'mean_t':>7s} {'p90_s':>6s} {'p90_t':>6s} {'fail%':>6s}")
    lines = ["E_* in paper px (medians); true px = translation in pixels of the 300 px crop; "
             "fail = E_scale+E_trans > 10 px or no estimate", head]
    for r in rows:
        image = f" {r.get('image', 'all'):{width}s}" if width else ""
        lines.append(
            f"{r['model'][:28]:28s} {r['set']:13s}{image} {r['n']:5d} {r['e_scale']:7.2f} {r['e_trans']:7.2f} {r['e_trans_true_px']:9.2f} "
            f"{r['e_scale_mean']:7.2f} {r['e_trans_mean']:7.2f} {r['e_scale_p90']:6.2f} {r['e_trans_p90']:6.2f} "
            f"{100 * r['failure_rate']:6.1f}"
        )
    return "\n".join(lines)
