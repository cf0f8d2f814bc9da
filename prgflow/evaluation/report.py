"""``prgflow eval``'s rows: any estimator name on the frozen sets (:func:`prgflow.evaluation.evaluate.evaluate`)."""

from __future__ import annotations

from prgflow.data.frozen import DEFAULT_N, SET_NAMES
from prgflow.estimators.registry import create_estimator
from prgflow.evaluation.evaluate import ONE_PAIR_KINDS, evaluate
from prgflow.table import Col, text_lines


def evaluate_named_model(
    model: str, sets=SET_NAMES, n: int = DEFAULT_N, source: str = "embedded:test", per_image: bool = False,
    presmooth: bool = True,
) -> list[dict]:
    """Rows per frozen set (and, with ``per_image``, per source image of each set: rows with an ``image`` key)
    for any estimator name of :func:`prgflow.estimators.create_estimator`.

    A network, ``NAME+lk`` and ``NET@RUNTIME`` run in batches of 64 pairs; a classical baseline one pair at a
    time on one thread (:data:`~prgflow.evaluation.evaluate.ONE_PAIR_KINDS`).  A network's rows are named
    after its weights and add its ``arch``, ``size`` and ``warps``.  ``presmooth``: a trained network's
    noise-adaptive pre-smoothing (:func:`~prgflow.estimators.create_estimator`); ``False`` measures the
    network as trained, the numbers of its ``eval.json``.
    """
    est = create_estimator(model, presmooth=presmooth)
    name, extra = None, {}
    if est.card.kind == "network":
        net = est.inner  # prgflow.estimator.Estimator
        name, extra = net.name, dict(arch=net.spec.arch, size=net.spec.size, warps=net.spec.warps)
    rows = evaluate(est, sets, n=n, source=source, one_pair_per_call=est.card.kind in ONE_PAIR_KINDS,
                    per_image=per_image, name=name)
    return [{**r.as_dict(), **extra} for r in rows]


EVAL_COLUMNS = (
    Col("model", "model", lambda v: v[:28], width=28), Col("set", "set", width=13),
    Col("n", "n", "d", width=5, align=">"), Col("e_scale", "E_scale", ".2f", width=7, align=">"),
    Col("e_trans", "E_trans", ".2f", width=7, align=">"), Col("e_trans_true_px", "(true px)", ".2f", width=9, align=">"),
    Col("e_scale_mean", "mean_s", ".2f", width=7, align=">"), Col("e_trans_mean", "mean_t", ".2f", width=7, align=">"),
    Col("e_scale_p90", "p90_s", ".2f", width=6, align=">"), Col("e_trans_p90", "p90_t", ".2f", width=6, align=">"),
    Col(lambda r: 100 * r["failure_rate"], "fail%", ".1f", width=6, align=">"),
)


def format_eval_table(rows: list[dict]) -> str:
    """The rows as a text table; rows with an ``image`` key (per source image) get an image column."""
    width = max([len(r.get("image", "")) for r in rows] + [0])
    cols = EVAL_COLUMNS if not width else (*EVAL_COLUMNS[:2], Col("image", "image", missing="all", width=width), *EVAL_COLUMNS[2:])
    lines = ["E_* in paper px (medians); true px = translation in pixels of the 300 px crop; "
             "fail = E_scale+E_trans > 10 px or no estimate", *text_lines(rows, cols)]
    return "\n".join(lines)
