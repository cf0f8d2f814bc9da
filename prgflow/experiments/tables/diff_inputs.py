"""Paper Table "DiffInputs": train / test on RGB (I), grey (G) and high-pass (Z(I)); VanillaNet4 Tx2,Sx2 large."""

from prgflow.experiments.spec import ERROR_COLUMNS, IDENTITY_PAPER, Row, RunSpec, TableSpec, paper_errors

RGB = RunSpec("vanilla", "large", "Tx2,Sx2")
GREY = RunSpec("vanilla", "large", "Tx2,Sx2", grey=True, input="G")
HIGH = RunSpec("vanilla", "large", "Tx2,Sx2", input="Z(I)")

TABLE = TableSpec(
    name="DiffInputs",
    title="Different network inputs, Testing (Training); VanillaNet4 Tx2,Sx2 large, supervised L2",
    caption="Quantitative evaluation of different network inputs using Tx2, Sx2 warping blocks for large model (<= 8.3 MB).",
    columns=ERROR_COLUMNS,
    rows=(
        Row("Identity", None, IDENTITY_PAPER),
        Row("I (I)", RGB, paper_errors(2.0, 8.5, 1.5, 12.5)),
        Row("G (I)", RGB, paper_errors(1.8, 6.3, 1.5, 12.3), test_input="G"),
        Row("G (G)", GREY, paper_errors(2.7, 14.1, 1.6, 12.7)),
        Row("Z(I) (Z(I))", HIGH, paper_errors(13.1, 9.4, 10.4, 16.0)),
        Row("G (Z(I))", HIGH, paper_errors(11.8, 20.7, 9.8, 19.8), test_input="G"),
        Row("I (Z(I))", HIGH, paper_errors(13.1, 22.5, 10.5, 20.1), test_input="I"),
        Row("Z(I) (G)", GREY, paper_errors(8.5, 19.8, 4.1, 17.6), test_input="Z(G)"),
        Row("Z(I) (I)", RGB, paper_errors(17.2, 20.1, 4.2, 17.4), test_input="Z(I)"),
    ),
    notes="A grey test input for an RGB network is the grey image in all three channels; Z is image minus Gaussian blur (sigma 2 px) plus 0.5.",
)
