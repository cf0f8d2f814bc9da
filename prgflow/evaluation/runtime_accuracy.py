"""What a runtime's arithmetic costs in accuracy: one model, several runtimes, the frozen sets.

Each runtime (``prgflow.deploy.runtimes.RUNTIMES``: fp32, bf16, int8 ...) runs
the same pairs of every frozen held-out set; the table gives each one's median
errors (paper px) and its change against the first runtime, the reference
(normally ``ort-fp32``).  The issue's limit for reduced precision is 0.3 px.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Callable

import numpy as np

from prgflow.table import Col, markdown_lines, yes_no

PRECISION_LIMIT_PX = 0.3  # the deployment target: at most this much median error against fp32


def runtime_accuracy(runners: Mapping[str, Callable[[np.ndarray], np.ndarray]], in_channels: int, n: int = 1000,
                     sets: tuple[str, ...] | None = None) -> list[dict]:
    """Rows ``{set, runtime, n, e_scale, e_trans, delta_e_scale, delta_e_trans, within_limit}``.

    ``runners``: name -> ``fn(x [B, 2C, 128, 128]) -> [B, 3]``, the first is the reference.  Each runs
    through the one evaluation (:func:`prgflow.evaluation.evaluate.evaluate`, as ``NET@RUNTIME``: the set's
    luma for a grey network), a whole set per call.
    """
    from prgflow.data import SET_NAMES, frozen_set
    from prgflow.estimators.runtime import runner_estimator
    from prgflow.evaluation.evaluate import evaluate

    if not runners:
        raise ValueError("need at least one runtime")
    estimators = {rt: runner_estimator(rt, fn, grey=in_channels == 1) for rt, fn in runners.items()}
    rows = []
    for name in sets or SET_NAMES:
        fs = frozen_set(name, n=n)
        ref = None
        for rt, est in estimators.items():
            (s,) = evaluate(est, [fs], batch=len(fs), progress=False)
            if ref is None:
                ref = s
            d_s, d_t = s.e_scale - ref.e_scale, s.e_trans - ref.e_trans
            rows.append(dict(set=name, runtime=rt, n=n, e_scale=s.e_scale, e_trans=s.e_trans, delta_e_scale=d_s,
                             delta_e_trans=d_t, within_limit=bool(max(d_s, d_t) <= PRECISION_LIMIT_PX)))
    return rows


ACCURACY_COLUMNS = (
    Col("set", "set"), Col("runtime", "runtime"), Col("e_scale", "E_scale", ".2f"), Col("e_trans", "E_trans", ".2f"),
    Col("delta_e_scale", "dE_scale", "+.2f"), Col("delta_e_trans", "dE_trans", "+.2f"),
    Col("within_limit", "within limit", yes_no),
)


def accuracy_change(fp32, int8, in_channels: int, n: int = 1000, sets: tuple[str, ...] | None = None) -> list[dict]:
    """Median errors (paper px) of two runners on the frozen sets, and the int8 - fp32 change."""
    rows = runtime_accuracy({"fp32": fp32, "int8": int8}, in_channels, n, sets)
    out = []
    for ref, q in zip(rows[0::2], rows[1::2]):  # per set: the fp32 row, then the int8 row
        out.append(dict(set=ref["set"], n=n, fp32_e_scale=ref["e_scale"], fp32_e_trans=ref["e_trans"],
                        int8_e_scale=q["e_scale"], int8_e_trans=q["e_trans"],
                        delta_e_scale=q["delta_e_scale"], delta_e_trans=q["delta_e_trans"]))
    return out



def runtime_accuracy_markdown(rows: list[dict], model: str, machine: str, command: str) -> str:
    ref = rows[0]["runtime"] if rows else "-"
    lines = [f"### Accuracy by runtime: {model}", "",
             f"Frozen held-out sets, {rows[0]['n'] if rows else 0} pairs each; median errors in paper px; "
             f"changes against `{ref}`; limit +{PRECISION_LIMIT_PX} px. Machine: {machine}.", "",
             f"Command: `{command}`", "", *markdown_lines(rows, ACCURACY_COLUMNS)]
    return "\n".join(lines) + "\n"
