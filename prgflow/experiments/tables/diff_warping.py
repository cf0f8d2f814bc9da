"""Paper Table "DiffWarping": IC-STN warp configurations of VanillaNet, large (<= 8.3 MB), supervised L2."""

from prgflow.experiments.spec import ERROR_COLUMNS, IDENTITY_PAPER, MODEL_COLUMNS, Row, RunSpec, TableSpec, paper_errors

PS1 = RunSpec("vanilla", "large", "PSx1")
T2S2 = RunSpec("vanilla", "large", "Tx2,Sx2")

TABLE = TableSpec(
    name="DiffWarping",
    title="Different warping combinations (VanillaNet, large, supervised L2, RGB)",
    caption="Quantitative evaluation of different warping combination for Pseudo-similarity estimation.",
    columns=ERROR_COLUMNS + MODEL_COLUMNS,
    rows=(
        Row("Identity", None, IDENTITY_PAPER),
        Row("VanillaNet1 (PSx1)", PS1, paper_errors(2.4, 15.0, 1.3, 12.5, 0.37, 2.07)),
        Row("VanillaNet1 (PSx1) DA", RunSpec("vanilla", "large", "PSx1", da=True), paper_errors(4.1, 17.7, 2.3, 14.2, 0.37, 2.07), test_da=True),
        Row("VanillaNet2 (PSx2)", RunSpec("vanilla", "large", "PSx2"), paper_errors(2.2, 9.9, 1.4, 12.4, 0.42, 2.17)),
        Row("VanillaNet2 (Sx1, Tx1)", RunSpec("vanilla", "large", "Sx1,Tx1"), paper_errors(2.5, 15.2, 1.5, 12.2, 0.46, 2.10)),
        Row("VanillaNet2 (Tx1, Sx1)", RunSpec("vanilla", "large", "Tx1,Sx1"), paper_errors(2.5, 15.1, 1.5, 12.5, 0.42, 2.15)),
        Row("VanillaNet4 (PSx4)", RunSpec("vanilla", "large", "PSx4"), paper_errors(2.3, 11.9, 1.5, 14.9, 0.42, 2.15)),
        Row("VanillaNet4 (Sx2, Tx2)", RunSpec("vanilla", "large", "Sx2,Tx2"), paper_errors(2.6, 15.4, 1.6, 12.6, 0.46, 2.08)),
        Row("VanillaNet4 (Tx2, Sx2)", T2S2, paper_errors(2.0, 8.5, 1.5, 12.5, 0.46, 2.08)),
        Row("VanillaNet4 (Tx2, Sx2) trained on gamma2", RunSpec("vanilla", "large", "Tx2,Sx2", gamma="gamma2"), paper_errors(2.7, 2.8, 4.6, 7.2, 0.46, 2.08)),
    ),
)
