"""Paper Table "TradMethods": the deep supervised network against classical methods, clean and DA (gamma1).

The classical rows come from :func:`prgflow.evaluation.classical.run_classical`
(``prgflow bench classical``); the paper's numbers from :mod:`prgflow.paper`.
"""

from prgflow.experiments.spec import Column, Row, RunSpec, TableSpec
from prgflow.paper import paper_row, paper_table

COLUMNS = (Column("e_scale", "gamma1"), Column("e_trans", "gamma1"), Column("e_scale", "gamma1", da=True), Column("e_trans", "gamma1", da=True), Column("ms_per_pair"))


PAPER = paper_table("TradMethods")


def _paper(method: str) -> dict:
    return paper_row(PAPER.name, method, with_empty=True) if method in PAPER.row_keys else {}


def _label(method: str) -> str:
    return f"{PAPER.row_label(method)} ({method})" if method in PAPER.row_keys else f"{method} (ours only, not in the paper)"


CLASSICAL = ("fft", "surf", "orb", "fast", "brisk", "harris", "ecc")

TABLE = TableSpec(
    name="TradMethods",
    title="PRGFlow (supervised VanillaNet4 Tx2,Sx2 large) against classical methods, gamma1",
    caption="Comparison of PRGFlow with different classical methods.",
    columns=COLUMNS,
    rows=(Row("Identity", None, _paper("identity")),
          Row("Supervised L_s", RunSpec("vanilla", "large", "Tx2,Sx2"), _paper("supervised"), run_da=RunSpec("vanilla", "large", "Tx2,Sx2", da=True)))
    + tuple(Row(_label(m), None, _paper(m), test_input=f"classical:{m}") for m in CLASSICAL),
    notes="Classical methods: the baselines package (SURF and BRISK are substitutes where OpenCV lacks them; see its cards). "
    "Times: ours are ms per pair on one thread of this machine (deep: batched inference); the paper's are MATLAB on one desktop thread.",
)
