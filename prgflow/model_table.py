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
        paper = PAPER_SIZES.get((spec.arch, spec.size, spec.warps))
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
