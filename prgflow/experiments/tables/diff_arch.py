"""Paper Tables "DiffArchLarge" and "DiffArchSmall": five architectures, Tx2,Sx2, supervised L2."""

from prgflow.experiments.spec import ERROR_COLUMNS, MODEL_COLUMNS, Row, RunSpec, TableSpec
from prgflow.paper import paper_row

ARCH_ROWS = (("VanillaNet4", "vanilla"), ("ResNet4", "resnet"), ("SqueezeNet4", "squeezenet"), ("MobileNet4", "mobilenet"), ("ShuffleNet4", "shufflenet"))


def _table(size: str) -> TableSpec:
    name = "DiffArchLarge" if size == "large" else "DiffArchSmall"
    budget = "<= 8.3 MB" if size == "large" else "<= 0.83 MB"
    return TableSpec(
        name=name,
        title=f"Different architectures, {size} ({budget}), Tx2,Sx2, supervised L2, RGB",
        caption=f"Quantitative evaluation of different network architectures using Tx2, Sx2 warping blocks for {size} model ({budget}).",
        columns=ERROR_COLUMNS + MODEL_COLUMNS,
        rows=(Row("Identity", None, paper_row(name, "Identity")),)
        + tuple(Row(label, RunSpec(arch, size, "Tx2,Sx2"), paper_row(name, label)) for label, arch in ARCH_ROWS),
    )


LARGE = _table("large")
SMALL = _table("small")
