"""Evaluate a named/pathed model on the frozen sets and format the rows."""

from __future__ import annotations

from prgflow.data.frozen import DEFAULT_N, SET_NAMES, frozen_set
from prgflow.evaluation.deep import evaluate_model


def evaluate_named_model(model: str, sets=SET_NAMES, n: int = DEFAULT_N, source: str = "embedded:test") -> list[dict]:
    from prgflow.estimator import Estimator

    est = Estimator.from_pretrained(model)
    frozen = [frozen_set(s, n, source) for s in sets]
    rows = evaluate_model(est.model, frozen, est.grey, name=est.name)
    for r in rows:
        r.update(arch=est.spec.arch, size=est.spec.size, warps=est.spec.warps)
    return rows


def format_eval_table(rows: list[dict]) -> str:
    head = (f"{'model':28s} {'set':13s} {'E_scale':>7s} {'E_trans':>7s} {'(true px)':>9s} "
            f"{'mean_s':>7s} {'mean_t':>7s} {'p90_s':>6s} {'p90_t':>6s} {'fail%':>6s}")
    lines = ["E_* in paper px (medians); true px = translation in pixels of the 300 px crop; "
             "fail = E_scale+E_trans > 10 px or no estimate", head]
    for r in rows:
        lines.append(
            f"{r['model'][:28]:28s} {r['set']:13s} {r['e_scale']:7.2f} {r['e_trans']:7.2f} {r['e_trans_true_px']:9.2f} "
            f"{r['e_scale_mean']:7.2f} {r['e_trans_mean']:7.2f} {r['e_scale_p90']:6.2f} {r['e_trans_p90']:6.2f} "
            f"{100 * r['failure_rate']:6.1f}"
        )
    return "\n".join(lines)
