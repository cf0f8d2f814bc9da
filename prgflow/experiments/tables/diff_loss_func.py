"""Paper Table "DiffLossFunc": self-supervised photometric losses (ResSqueezeNet PSx1) vs supervised (VanillaNet1 PSx1)."""

from prgflow.experiments.spec import ERROR_COLUMNS, IDENTITY_PAPER, MODEL_COLUMNS, Row, RunSpec, TableSpec, paper_errors

SELF_SUPERVISED = (
    ("Robust(I, C(I))", paper_errors(12.9, 25.2, 7.2, 11.7, 1.01, 2.18)),
    ("SSIM(I)", paper_errors(3.4, 21.2, 6.0, 13.8, 1.01, 2.18)),
    ("SSIM(I) + 0.1*L1(C(I))", paper_errors(2.0, 16.1, 6.2, 14.6, 1.01, 2.18)),
    ("SSIM(I) + 0.1*L1(Z(I))", paper_errors(2.7, 16.6, 6.4, 13.6, 1.01, 2.18)),
)
# ours, not in the paper: the same SSIM loss with the regularisers of SelfSupervisedLoss
REGULARISED = (("symmetric", True), ("blur_sigmas", (0.0, 2.0, 4.0)), ("range_weight", 1.0))
NOT_REPRODUCED = "event-camera input DB(E) of EVDodgeNet: no event data here"

TABLE = TableSpec(
    name="DiffLossFunc",
    title="Different loss functions, PSx1, large",
    caption="Quantitative evaluation of different loss functions using PS x 1 warping block for large model (<= 8.3 MB).",
    columns=ERROR_COLUMNS + MODEL_COLUMNS,
    rows=(Row("Identity", None, IDENTITY_PAPER), Row("Supervised L_s (VanillaNet1)", RunSpec("vanilla", "large", "PSx1"), paper_errors(2.4, 15.0, 1.3, 12.5, 0.37, 2.07)))
    + tuple(Row(f"D_{spec} (ResSqueezeNet1)", RunSpec("ressqueezenet", "large", "PSx1", loss=spec), paper) for spec, paper in SELF_SUPERVISED)
    + (
        Row("D_SSIM(I), symmetric + blur pyramid + range penalty (ResSqueezeNet1; ours, not in the paper)",
            RunSpec("ressqueezenet", "large", "PSx1", loss="SSIM(I)", self_supervised=REGULARISED)),
        Row("D_L1(DB(E)) (EVDodgeNet)", None, paper_errors(5.4, 17.7, 3.7, 16.5, 4.92, 3.6), test_input="-"),
        Row("D_Chab(DB(E)) (EVDodgeNet)", None, paper_errors(5.1, 17.1, 3.4, 16.7, 4.92, 3.6), test_input="-"),
        Row("Supervised DB(E) (EVDodgeNet)", None, paper_errors(4.1, 16.2, 3.3, 15.1, 4.92, 3.6), test_input="-"),
    ),
    notes=(
        "C is a Harris cornerness heatmap (the paper used SuperPoint's, whose weights are not available offline). "
        "The paper's ResSqueezeNet is 'half-sized (<= 4.15 MB)' yet lists 2.18 M parameters; ours fills the large budget. "
        f"Rows marked '-' are not reproduced ({NOT_REPRODUCED})."
    ),
)
