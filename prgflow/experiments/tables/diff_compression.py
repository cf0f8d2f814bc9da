"""Paper Table "DiffCompression": VanillaNet1 PSx1 large -> small by dropping weights, L_Proj or L_TS; clean and DA."""

from prgflow.experiments.spec import ERROR_COLUMNS, Column, Row, RunSpec, TableSpec
from prgflow.paper import paper_row

TEACHER = RunSpec("vanilla", "large", "PSx1")
TEACHER_DA = RunSpec("vanilla", "large", "PSx1", da=True)
DA_COLUMNS = tuple(Column(c.metric, c.gamma, da=True) for c in ERROR_COLUMNS)


def _paper(label: str) -> dict:
    return paper_row("DiffCompression", label)


def _student(method: str, teacher: RunSpec) -> RunSpec:
    return RunSpec("vanilla", "small", "PSx1", da=teacher.da, method=method, teacher=None if method == "scratch" else teacher)


TABLE = TableSpec(
    name="DiffCompression",
    title="Compression of VanillaNet1 PSx1 from large (<= 8.3 MB) to small (<= 0.83 MB)",
    caption="Quantitative evaluation of different compression methods using PS x 1 warping.",
    columns=ERROR_COLUMNS + DA_COLUMNS,
    rows=(
        Row("Identity", None, _paper("Identity")),
        Row("Teacher from Scratch", TEACHER, _paper("Teacher from Scratch"), run_da=TEACHER_DA),
        Row("Student from Scratch", _student("scratch", TEACHER), _paper("Student from Scratch"), run_da=_student("scratch", TEACHER_DA)),
        Row("Projection Loss Student", _student("projection", TEACHER), _paper("Projection Loss Student"), run_da=_student("projection", TEACHER_DA)),
        Row("Model Distillation Student", _student("distill", TEACHER), _paper("Model Distillation Student"), run_da=_student("distill", TEACHER_DA)),
    ),
    notes="DA columns: trained and tested with data augmentation. The projection student is trained jointly with its own large teacher (L_Proj, lambda = 1, 1, 0.1).",
)
