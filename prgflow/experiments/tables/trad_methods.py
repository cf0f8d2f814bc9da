"""Paper Table "TradMethods": the deep supervised network against classical methods, clean and DA (gamma1).

The classical rows come from :func:`prgflow.evaluation.classical.run_classical`
(``prgflow bench classical``); the paper's numbers from its ``trad_methods.json``.
"""

from prgflow.evaluation.tables import load_paper_table
from prgflow.experiments.spec import Column, Row, RunSpec, TableSpec

COLUMNS = (Column("e_scale", "gamma1"), Column("e_trans", "gamma1"), Column("e_scale", "gamma1", da=True), Column("e_trans", "gamma1", da=True), Column("ms_per_pair"))


def _paper(method: str) -> dict:
    r = load_paper_table("trad_methods")["rows"].get(method)
    if r is None:
        return {}
    return {"e_scale/gamma1": r["e_scale"], "e_trans/gamma1": r["e_trans"], "e_scale/gamma1/da": r["e_scale_da"], "e_trans/gamma1/da": r["e_trans_da"], "ms_per_pair": r["ms_per_pair"]}


def _label(method: str) -> str:
    r = load_paper_table("trad_methods")["rows"].get(method)
    return f"{r['paper_name']} ({method})" if r else f"{method} (ours only, not in the paper)"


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
