"""Rows for ``prgflow models``: our sizes and FLOPs beside the paper's."""

from __future__ import annotations

from prgflow.models import REGISTERED, count_flops, count_params, create_model_from_spec, model_mb

# (arch, size, warps) -> (params in M, GFLOPs) as printed in the paper's tables
PAPER_SIZES: dict[tuple[str, str, str], tuple[float, float]] = {
    ("vanilla", "large", "PSx1"): (2.07, 0.37),
    ("vanilla", "large", "PSx2"): (2.17, 0.42),
    ("vanilla", "large", "Sx1,Tx1"): (2.10, 0.46),
    ("vanilla", "large", "Tx1,Sx1"): (2.15, 0.42),
    ("vanilla", "large", "PSx4"): (2.15, 0.42),
    ("vanilla", "large", "Sx2,Tx2"): (2.08, 0.46),
    ("vanilla", "large", "Tx2,Sx2"): (2.08, 0.46),
    ("resnet", "large", "Tx2,Sx2"): (2.12, 0.59),
    ("squeezenet", "large", "Tx2,Sx2"): (2.12, 2.20),
    ("mobilenet", "large", "Tx2,Sx2"): (2.04, 0.41),
    ("shufflenet", "large", "Tx2,Sx2"): (2.10, 1.20),
    ("vanilla", "small", "Tx2,Sx2"): (0.21, 0.18),
    ("resnet", "small", "Tx2,Sx2"): (0.20, 0.20),
    ("squeezenet", "small", "Tx2,Sx2"): (0.20, 0.19),
    ("mobilenet", "small", "Tx2,Sx2"): (0.20, 0.16),
    ("shufflenet", "small", "Tx2,Sx2"): (0.21, 0.13),
    ("ressqueezenet", "large", "PSx1"): (2.18, 1.01),
}


def model_rows(pattern: str = "*") -> list[dict]:
    import fnmatch

    rows = []
    for spec in REGISTERED:
        if not fnmatch.fnmatch(spec.name, pattern):
            continue
        m = create_model_from_spec(spec)
        # the half-resolution variants are ours: no paper row to compare with
        paper = PAPER_SIZES.get((spec.arch, spec.size, spec.warps)) if spec.resolution == 128 else None
        rows.append({
            "name": spec.name, "arch": spec.arch, "size": spec.size, "warps": spec.warps,
            "params": count_params(m), "mb": round(model_mb(m), 4),
            "gflops": round(count_flops(m, spec.in_channels) / 1e9, 4),
            "width": m.spec.widths.width, "hidden": m.spec.widths.hidden,
            "paper_params_m": paper[0] if paper else None, "paper_gflops": paper[1] if paper else None,
        })
    return rows


def pretrained_rows() -> list[dict]:
    from prgflow.estimator import Estimator

    return Estimator.list_pretrained()


# The targets (paper px, median E_scale / E_trans on gamma1 unless noted) = the paper's numbers.
PAPER_TARGETS = {
    "resnet4-t2s2-large": ("gamma1", 1.7, 0.9),
    "vanilla4-t2s2-large": ("gamma1", 1.9, 1.5),
    "squeezenet4-t2s2-small": ("gamma1", 2.4, 4.0),
    "resnet4-t2s2-small": ("gamma1", 4.4, 2.4),
    "vanilla4-t2s2-large-gamma2": ("gamma2", 2.8, 7.2),
}


TEST_SOURCE = "embedded:test"


def eval_by_set(evals: list[dict]) -> dict[str, dict]:
    """A shipped model's eval rows by set: ``gamma1-clean`` ... for the held-out photographs,
    ``proc-gamma1-clean`` ... for the generalisation rows on procedural images."""
    return {(e["set"] if e.get("source", TEST_SOURCE) == TEST_SOURCE else "proc-" + e["set"]): e for e in evals}


def pretrained_markdown() -> str:
    """The README's table of shipped models, from the eval.json files beside the weights."""
    rows = pretrained_rows()
    if not rows:
        return "No pretrained weights are installed yet."
    out = [
        "Median errors in paper px on the frozen held-out sets (1000 pairs each, embedded test photographs), "
        "and on procedural images from a seed range never trained on (generalisation). "
        "`fail` = share of pairs with E_scale + E_trans > 10 px. From `prgflow eval NAME`; "
        "trained on a 2-core CPU (steps in the last column).",
        "",
        "| name | arch | size | trained on | gamma1 E_s / E_t | gamma1 DA | gamma2 | gamma2 DA | fail gamma1 / DA | procedural gamma1 | paper target | steps |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ev = eval_by_set(r["eval"])

        def cell(key: str) -> str:
            e = ev.get(key)
            return "--" if e is None else f"{e['e_scale']:.1f} / {e['e_trans']:.1f}"

        def fail(key: str) -> str:
            e = ev.get(key)
            return "--" if e is None else f"{100 * e['failure_rate']:.0f} %"

        tgt = PAPER_TARGETS.get(r["name"])
        tgt_s = "--" if tgt is None else f"{tgt[0]}: {tgt[1]} / {tgt[2]}"
        steps = r["trained_steps"] if r["trained_steps"] is not None else "?"
        if r["warm_start_steps"]:
            steps = f"{r['warm_start_steps']} + {steps}"
        out.append(
            f"| `{r['name']}` | {r['arch']} | {r['size']} | {r['gamma']} | {cell('gamma1-clean')} | {cell('gamma1-da')} | "
            f"{cell('gamma2-clean')} | {cell('gamma2-da')} | {fail('gamma1-clean')} / {fail('gamma1-da')} | "
            f"{cell('proc-gamma1-clean')} | {tgt_s} | {steps} |"
        )
    return "\n".join(out)
