"""Paper Table "DiffLossFunc": self-supervised photometric losses (ResSqueezeNet PSx1) vs supervised (VanillaNet1 PSx1)."""

from prgflow.experiments.spec import ERROR_COLUMNS, MODEL_COLUMNS, Row, RunSpec, TableSpec
from prgflow.paper import paper_row

SELF_SUPERVISED = ("Robust(I, C(I))", "SSIM(I)", "SSIM(I) + 0.1*L1(C(I))", "SSIM(I) + 0.1*L1(Z(I))")
# ours, not in the paper: the same SSIM loss with the regularisers of SelfSupervisedLoss
REGULARISED = (("symmetric", True), ("blur_sigmas", (0.0, 2.0, 4.0)), ("range_weight", 1.0))
NOT_REPRODUCED = "event-camera input DB(E) of EVDodgeNet: no event data here"


def _row(label: str, run: RunSpec | None, **kw) -> Row:
    return Row(label, run, paper_row("DiffLossFunc", label), **kw)


TABLE = TableSpec(
    name="DiffLossFunc",
    title="Different loss functions, PSx1, large",
    caption="Quantitative evaluation of different loss functions using PS x 1 warping block for large model (<= 8.3 MB).",
    columns=ERROR_COLUMNS + MODEL_COLUMNS,
    rows=(_row("Identity", None), _row("Supervised L_s (VanillaNet1)", RunSpec("vanilla", "large", "PSx1")))
    + tuple(_row(f"D_{spec} (ResSqueezeNet1)", RunSpec("ressqueezenet", "large", "PSx1", loss=spec)) for spec in SELF_SUPERVISED)
    + (
        Row("D_SSIM(I), symmetric + blur pyramid + range penalty (ResSqueezeNet1; ours, not in the paper)",
            RunSpec("ressqueezenet", "large", "PSx1", loss="SSIM(I)", self_supervised=REGULARISED)),
        _row("D_L1(DB(E)) (EVDodgeNet)", None, test_input="-"),
        _row("D_Chab(DB(E)) (EVDodgeNet)", None, test_input="-"),
        _row("Supervised DB(E) (EVDodgeNet)", None, test_input="-"),
    ),
    notes=(
        "C is a Harris cornerness heatmap (the paper used SuperPoint's, whose weights are not available offline). "
        "The paper's ResSqueezeNet is 'half-sized (<= 4.15 MB)' yet lists 2.18 M parameters; ours fills the large budget. "
        f"Rows marked '-' are not reproduced ({NOT_REPRODUCED})."
    ),
)
