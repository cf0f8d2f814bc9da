"""Paper Table "DiffInputs": train / test on RGB (I), grey (G) and high-pass (Z(I)); VanillaNet4 Tx2,Sx2 large."""

from prgflow.experiments.spec import ERROR_COLUMNS, Row, RunSpec, TableSpec
from prgflow.paper import paper_row

RGB = RunSpec("vanilla", "large", "Tx2,Sx2")
GREY = RunSpec("vanilla", "large", "Tx2,Sx2", grey=True, input="G")
HIGH = RunSpec("vanilla", "large", "Tx2,Sx2", input="Z(I)")

def _row(label: str, run: RunSpec | None, **kw) -> Row:
    return Row(label, run, paper_row("DiffInputs", label), **kw)


TABLE = TableSpec(
    name="DiffInputs",
    title="Different network inputs, Testing (Training); VanillaNet4 Tx2,Sx2 large, supervised L2",
    caption="Quantitative evaluation of different network inputs using Tx2, Sx2 warping blocks for large model (<= 8.3 MB).",
    columns=ERROR_COLUMNS,
    rows=(
        _row("Identity", None),
        _row("I (I)", RGB),
        _row("G (I)", RGB, test_input="G"),
        _row("G (G)", GREY),
        _row("Z(I) (Z(I))", HIGH),
        _row("G (Z(I))", HIGH, test_input="G"),
        _row("I (Z(I))", HIGH, test_input="I"),
        _row("Z(I) (G)", GREY, test_input="Z(G)"),
        _row("Z(I) (I)", RGB, test_input="Z(I)"),
    ),
    notes="A grey test input for an RGB network is the grey image in all three channels; Z is image minus Gaussian blur (sigma 2 px) plus 0.5.",
)
