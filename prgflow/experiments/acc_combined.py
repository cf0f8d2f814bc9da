"""Paper Fig. "AccCombined": accuracy, accuracy per kilo-parameter and per kilo-OP of the five
architectures, small and large (Tx2,Sx2), from the DiffArchSmall / DiffArchLarge rows.

    A = (1 - (E_scale + E_trans) / (I_scale + I_trans)) * 100 %        (paper Eq. Acc, gamma1)

with ``I`` the identity row of the same table (ours for ours, the paper's for
the paper's).  "Per kilo-OP" divides by FLOPs / 1000 (the paper's OPs are
FLOPs here; one multiply-add = 2 FLOPs, :func:`prgflow.models.count_flops`).
"""

from __future__ import annotations

from prgflow.io_utils import atomic_path
from prgflow.metrics import accuracy
from prgflow.optional import pyplot

SHORT = {"VanillaNet4": "VN", "ResNet4": "RN", "SqueezeNet4": "SqN", "MobileNet4": "MN", "ShuffleNet4": "ShN"}


def accuracy_rows(rows: list[dict], which: str) -> list[dict]:
    """``which`` = "ours" | "paper": ``[{name, acc, acc_per_kparam, acc_per_kop}]`` for the architecture rows."""
    ident = next(r[which] for r in rows if r["label"] == "Identity")
    out = []
    for r in rows:
        if r["label"] not in SHORT:
            continue
        v = r[which]
        if v.get("e_scale/gamma1") is None:
            continue
        acc = accuracy(v["e_scale/gamma1"], v["e_trans/gamma1"], ident["e_scale/gamma1"], ident["e_trans/gamma1"])
        out.append({
            "name": SHORT[r["label"]],
            "acc": acc,
            "acc_per_kparam": acc / (v["params_m"] * 1e3),
            "acc_per_kop": acc / (v["flops_g"] * 1e6),
        })
    return out


def plot_acc_combined(small: list[dict], large: list[dict], path: str, subtitle: str) -> None:
    """Three panels of grouped bars (small blue, large orange), ours solid and the paper's hatched."""
    plt = pyplot("the accuracy bar chart")
    import numpy as np

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    metrics = (("acc", "Accuracy (%)"), ("acc_per_kparam", "Accuracy per kilo-param"), ("acc_per_kop", "Accuracy per kilo-OP"))
    names = list(SHORT.values())
    x = np.arange(len(names))
    series = [("small ours", small, "ours", "tab:blue", ""), ("small paper", small, "paper", "tab:blue", "//"),
              ("large ours", large, "ours", "tab:orange", ""), ("large paper", large, "paper", "tab:orange", "//")]
    for ax, (key, label) in zip(axes, metrics):
        for k, (name, data, which, colour, hatch) in enumerate(series):
            vals = {d["name"]: d[key] for d in data[which]}
            ys = [vals.get(n, np.nan) for n in names]
            ax.bar(x + (k - 1.5) * 0.2, ys, 0.2, label=name, color=colour if not hatch else "white", edgecolor=colour, hatch=hatch)
        ax.set_xticks(x, names)
        ax.set_title(label)
        ax.axhline(0, color="k", lw=0.5)
    axes[0].legend(fontsize=7)
    import textwrap

    fig.suptitle("\n".join(textwrap.wrap(subtitle, 180)), fontsize=8)  # the command and budget, on as many lines as they need
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
