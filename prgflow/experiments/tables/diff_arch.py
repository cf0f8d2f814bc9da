"""Paper Tables "DiffArchLarge" and "DiffArchSmall": five architectures, Tx2,Sx2, supervised L2."""

from prgflow.experiments.spec import ERROR_COLUMNS, IDENTITY_PAPER, MODEL_COLUMNS, Row, RunSpec, TableSpec, paper_errors

ARCH_ROWS = (("VanillaNet4", "vanilla"), ("ResNet4", "resnet"), ("SqueezeNet4", "squeezenet"), ("MobileNet4", "mobilenet"), ("ShuffleNet4", "shufflenet"))

PAPER_LARGE = {
    "vanilla": paper_errors(1.9, 6.4, 1.5, 12.4, 0.46, 2.08),
    "resnet": paper_errors(1.7, 15.1, 0.9, 10.1, 0.59, 2.12),
    "squeezenet": paper_errors(2.1, 5.7, 2.2, 13.8, 2.20, 2.12),
    "mobilenet": paper_errors(4.0, 14.2, 1.6, 12.0, 0.41, 2.04),
    "shufflenet": paper_errors(6.4, 17.4, 3.0, 13.9, 1.20, 2.10),
}
PAPER_SMALL = {
    "vanilla": paper_errors(3.3, 8.9, 3.1, 14.0, 0.18, 0.21),
    "resnet": paper_errors(4.4, 12.5, 2.4, 12.1, 0.20, 0.20),
    "squeezenet": paper_errors(2.4, 5.6, 4.0, 14.9, 0.19, 0.20),
    "mobilenet": paper_errors(8.3, 18.7, 3.7, 13.4, 0.16, 0.20),
    "shufflenet": paper_errors(8.3, 17.6, 4.6, 15.7, 0.13, 0.21),
}


def _table(size: str, paper: dict) -> TableSpec:
    budget = "<= 8.3 MB" if size == "large" else "<= 0.83 MB"
    return TableSpec(
        name="DiffArchLarge" if size == "large" else "DiffArchSmall",
        title=f"Different architectures, {size} ({budget}), Tx2,Sx2, supervised L2, RGB",
        caption=f"Quantitative evaluation of different network architectures using Tx2, Sx2 warping blocks for {size} model ({budget}).",
        columns=ERROR_COLUMNS + MODEL_COLUMNS,
        rows=(Row("Identity", None, IDENTITY_PAPER),)
        + tuple(Row(label, RunSpec(arch, size, "Tx2,Sx2"), paper[arch]) for label, arch in ARCH_ROWS),
    )


LARGE = _table("large", PAPER_LARGE)
SMALL = _table("small", PAPER_SMALL)
