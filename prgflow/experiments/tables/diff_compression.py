"""Paper Table "DiffCompression": VanillaNet1 PSx1 large -> small by dropping weights, L_Proj or L_TS; clean and DA."""

from prgflow.experiments.spec import ERROR_COLUMNS, Column, Row, RunSpec, TableSpec

TEACHER = RunSpec("vanilla", "large", "PSx1")
TEACHER_DA = RunSpec("vanilla", "large", "PSx1", da=True)
DA_COLUMNS = tuple(Column(c.metric, c.gamma, da=True) for c in ERROR_COLUMNS)


def _paper(clean: tuple, da: tuple) -> dict:
    keys = [c.key for c in ERROR_COLUMNS + DA_COLUMNS]
    return dict(zip(keys, clean + da))


def _student(method: str, teacher: RunSpec) -> RunSpec:
    return RunSpec("vanilla", "small", "PSx1", da=teacher.da, method=method, teacher=None if method == "scratch" else teacher)


TABLE = TableSpec(
    name="DiffCompression",
    title="Compression of VanillaNet1 PSx1 from large (<= 8.3 MB) to small (<= 0.83 MB)",
    caption="Quantitative evaluation of different compression methods using PS x 1 warping.",
    columns=ERROR_COLUMNS + DA_COLUMNS,
    rows=(
        Row("Identity", None, _paper((11.4, 22.8, 10.3, 20.4), (11.4, 22.8, 10.3, 20.4))),
        Row("Teacher from Scratch", TEACHER, _paper((2.4, 15.0, 1.3, 12.5), (4.3, 17.2, 2.5, 14.1)), run_da=TEACHER_DA),
        Row("Student from Scratch", _student("scratch", TEACHER), _paper((3.5, 9.9, 2.8, 13.2), (4.2, 16.8, 4.2, 16.0)), run_da=_student("scratch", TEACHER_DA)),
        Row("Projection Loss Student", _student("projection", TEACHER), _paper((3.7, 10.9, 2.8, 13.1), (8.0, 17.7, 4.2, 15.2)), run_da=_student("projection", TEACHER_DA)),
        Row("Model Distillation Student", _student("distill", TEACHER), _paper((3.8, 12.3, 2.7, 13.4), (7.2, 17.7, 4.0, 15.2)), run_da=_student("distill", TEACHER_DA)),
    ),
    notes="DA columns: trained and tested with data augmentation. The projection student is trained jointly with its own large teacher (L_Proj, lambda = 1, 1, 0.1).",
)
