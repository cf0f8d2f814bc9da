"""Paper Table "DiffWarping": IC-STN warp configurations of VanillaNet, large (<= 8.3 MB), supervised L2."""

from prgflow.experiments.spec import ERROR_COLUMNS, MODEL_COLUMNS, Row, RunSpec, TableSpec
from prgflow.paper import paper_row

PS1 = RunSpec("vanilla", "large", "PSx1")
T2S2 = RunSpec("vanilla", "large", "Tx2,Sx2")

def _row(label: str, run: RunSpec | None, **kw) -> Row:
    return Row(label, run, paper_row("DiffWarping", label), **kw)


TABLE = TableSpec(
    name="DiffWarping",
    title="Different warping combinations (VanillaNet, large, supervised L2, RGB)",
    caption="Quantitative evaluation of different warping combination for Pseudo-similarity estimation.",
    columns=ERROR_COLUMNS + MODEL_COLUMNS,
    rows=(
        _row("Identity", None),
        _row("VanillaNet1 (PSx1)", PS1),
        _row("VanillaNet1 (PSx1) DA", RunSpec("vanilla", "large", "PSx1", da=True), test_da=True),
        _row("VanillaNet2 (PSx2)", RunSpec("vanilla", "large", "PSx2")),
        _row("VanillaNet2 (Sx1, Tx1)", RunSpec("vanilla", "large", "Sx1,Tx1")),
        _row("VanillaNet2 (Tx1, Sx1)", RunSpec("vanilla", "large", "Tx1,Sx1")),
        _row("VanillaNet4 (PSx4)", RunSpec("vanilla", "large", "PSx4")),
        _row("VanillaNet4 (Sx2, Tx2)", RunSpec("vanilla", "large", "Sx2,Tx2")),
        _row("VanillaNet4 (Tx2, Sx2)", T2S2),
        _row("VanillaNet4 (Tx2, Sx2) trained on gamma2", RunSpec("vanilla", "large", "Tx2,Sx2", gamma="gamma2")),
    ),
)
