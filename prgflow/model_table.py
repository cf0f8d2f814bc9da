"""Rows for ``prgflow models``: our sizes and FLOPs beside the paper's."""

from __future__ import annotations

from prgflow.models import REGISTERED, count_flops, count_params, create_model_from_spec, model_mb
from prgflow.paper import paper_value
from prgflow.table import Col, markdown_lines

# (arch, size, warps) -> the paper's (table, row) that prints its size
SIZE_ROWS: dict[tuple[str, str, str], tuple[str, str]] = {
    ("vanilla", "large", "PSx1"): ("DiffWarping", "VanillaNet1 (PSx1)"),
    ("vanilla", "large", "PSx2"): ("DiffWarping", "VanillaNet2 (PSx2)"),
    ("vanilla", "large", "Sx1,Tx1"): ("DiffWarping", "VanillaNet2 (Sx1, Tx1)"),
    ("vanilla", "large", "Tx1,Sx1"): ("DiffWarping", "VanillaNet2 (Tx1, Sx1)"),
    ("vanilla", "large", "PSx4"): ("DiffWarping", "VanillaNet4 (PSx4)"),
    ("vanilla", "large", "Sx2,Tx2"): ("DiffWarping", "VanillaNet4 (Sx2, Tx2)"),
    ("vanilla", "large", "Tx2,Sx2"): ("DiffWarping", "VanillaNet4 (Tx2, Sx2)"),
    ("resnet", "large", "Tx2,Sx2"): ("DiffArchLarge", "ResNet4"),
    ("squeezenet", "large", "Tx2,Sx2"): ("DiffArchLarge", "SqueezeNet4"),
    ("mobilenet", "large", "Tx2,Sx2"): ("DiffArchLarge", "MobileNet4"),
    ("shufflenet", "large", "Tx2,Sx2"): ("DiffArchLarge", "ShuffleNet4"),
    ("vanilla", "small", "Tx2,Sx2"): ("DiffArchSmall", "VanillaNet4"),
    ("resnet", "small", "Tx2,Sx2"): ("DiffArchSmall", "ResNet4"),
    ("squeezenet", "small", "Tx2,Sx2"): ("DiffArchSmall", "SqueezeNet4"),
    ("mobilenet", "small", "Tx2,Sx2"): ("DiffArchSmall", "MobileNet4"),
    ("shufflenet", "small", "Tx2,Sx2"): ("DiffArchSmall", "ShuffleNet4"),
    ("ressqueezenet", "large", "PSx1"): ("DiffLossFunc", "D_SSIM(I) (ResSqueezeNet1)"),
}
# (arch, size, warps) -> (params in M, GFLOPs) as printed in the paper's tables (prgflow.paper)
PAPER_SIZES: dict[tuple[str, str, str], tuple[float, float]] = {
    key: (paper_value(t, row, "params_m"), paper_value(t, row, "flops_g")) for key, (t, row) in SIZE_ROWS.items()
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


# The targets (paper px, median E_scale / E_trans on gamma1 unless noted) = the paper's numbers:
# shipped model -> (gamma, the paper's table and row)
TARGET_ROWS = {
    "resnet4-t2s2-large": ("gamma1", "DiffArchLarge", "ResNet4"),
    "vanilla4-t2s2-large": ("gamma1", "DiffArchLarge", "VanillaNet4"),
    "squeezenet4-t2s2-small": ("gamma1", "DiffArchSmall", "SqueezeNet4"),
    "resnet4-t2s2-small": ("gamma1", "DiffArchSmall", "ResNet4"),
    "vanilla4-t2s2-large-gamma2": ("gamma2", "DiffWarping", "VanillaNet4 (Tx2, Sx2) trained on gamma2"),
}
PAPER_TARGETS = {name: (g, paper_value(t, row, f"e_scale/{g}"), paper_value(t, row, f"e_trans/{g}"))
                 for name, (g, t, row) in TARGET_ROWS.items()}


TEST_SOURCE = "embedded:test"


def eval_by_set(evals: list[dict]) -> dict[str, dict]:
    """A shipped model's eval rows by set: ``gamma1-clean`` ... for the held-out photographs,
    ``proc-gamma1-clean`` ... for the generalisation rows on procedural images."""
    return {(e["set"] if e.get("source", TEST_SOURCE) == TEST_SOURCE else "proc-" + e["set"]): e for e in evals}


def _errors(key: str):
    """``E_s / E_t`` of one set of a shipped model's eval rows."""
    def cell(r: dict) -> str | None:
        e = eval_by_set(r["eval"]).get(key)
        return None if e is None else f"{e['e_scale']:.1f} / {e['e_trans']:.1f}"

    return cell


def _fails(r: dict) -> str:
    ev = eval_by_set(r["eval"])
    return " / ".join("--" if ev.get(k) is None else f"{100 * ev[k]['failure_rate']:.0f} %" for k in ("gamma1-clean", "gamma1-da"))


def _target(r: dict) -> str | None:
    tgt = PAPER_TARGETS.get(r["name"])
    return None if tgt is None else f"{tgt[0]}: {tgt[1]} / {tgt[2]}"


def _steps(r: dict) -> str:
    steps = r["trained_steps"] if r["trained_steps"] is not None else "?"
    return f"{r['warm_start_steps']} + {steps}" if r["warm_start_steps"] else str(steps)


PRETRAINED_COLUMNS = (
    Col("name", "name", lambda v: f"`{v}`"), Col("arch", "arch"), Col("size", "size"), Col(lambda r: str(r["gamma"]), "trained on"),
    Col(_errors("gamma1-clean"), "gamma1 E_s / E_t", missing="--"), Col(_errors("gamma1-da"), "gamma1 DA", missing="--"),
    Col(_errors("gamma2-clean"), "gamma2", missing="--"), Col(_errors("gamma2-da"), "gamma2 DA", missing="--"),
    Col(_fails, "fail gamma1 / DA"), Col(_errors("proc-gamma1-clean"), "procedural gamma1", missing="--"),
    Col(_target, "paper target", missing="--"), Col(_steps, "steps"),
)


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
        *markdown_lines(rows, PRETRAINED_COLUMNS),
    ]
    return "\n".join(out)
