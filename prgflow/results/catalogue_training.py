"""Training entries: the shipped models (weights, config, evaluation, curve), each made by its recipe.

Each ``configs/NAME.yaml`` names the ``prgflow train`` and ``prgflow publish`` lines that made the
shipped model (its header; ``tests/test_report.py`` checks the entries say the same).  They run only
with ``prgflow report --training``: the recipes took 1 to 13 hours each on the 2-core CPU.

``prgflow train`` refuses a run folder that already holds a run unless ``--resume`` is given, so an
interrupted training entry is continued by hand (``prgflow train configs/NAME.yaml --resume``),
then ``prgflow report --training --only model-NAME`` publishes and records it.
"""

from __future__ import annotations

from prgflow.results.entry import Entry, prgflow
from prgflow.results.registry import register

# shipped model -> (the publish folder its config's header names, rough hours of its recipe on the 2-core CPU:
# the last elapsed_s of each stage in docs/models/NAME/train_log.csv, summed)
SHIPPED: dict[str, tuple[str, float]] = {
    "resnet4-t2s2-large": ("runs/resnet4-t2s2-large/stage-9", 13.2),
    "resnet4-t2s2-large-da": ("runs/resnet4-t2s2-large-da/stage-2", 1.3),
    "resnet4-t2s2-small": ("runs/resnet4-t2s2-small/stage-3", 2.9),
    "squeezenet4-t2s2-small": ("runs/squeezenet4-t2s2-small/stage-4", 7.0),
    "vanilla1-ps1-small-half": ("runs/vanilla1-ps1-small-half", 1.0),
    "vanilla4-t2s2-large": ("runs/vanilla4-t2s2-large/stage-3", 3.0),
    "vanilla4-t2s2-large-gamma2": ("runs/vanilla4-t2s2-large-gamma2/stage-6", 8.2),
    "vanilla4-t2s2-small-half": ("runs/vanilla4-t2s2-small-half", 1.1),
    "vanilla4-t2s2-small-half-gamma2": ("runs/vanilla4-t2s2-small-half-gamma2/stage-4", 2.9),
}

DOCS_FILES = ("config.json", "eval.json", "train_log.csv", "training_curve.png")
PACKAGE_FILES = ("config.json", "eval.json", "model.safetensors")
ROOTS = "--package-root {out}/prgflow/pretrained --docs-root {out}/docs/models"
QUICK_TRAIN = ("--stages 1 --out-dir {work}/run --set max_steps=2 --set val_pairs=4 --set log_every=1 "
               "--set checkpoint_every=1 --no-progress")


def shipped_model(name: str, run_dir: str, hours: float) -> Entry:
    return Entry(
        name=f"model-{name}",
        kind="training",
        summary=f"the shipped {name}: weights, config, frozen-set evaluation, training log and curve",
        outputs=tuple(f"docs/models/{name}/{f}" for f in DOCS_FILES) + tuple(f"prgflow/pretrained/{name}/{f}" for f in PACKAGE_FILES),
        steps=(prgflow(f"train configs/{name}.yaml"), prgflow(f"publish {run_dir} {name} {ROOTS}")),
        quick=(prgflow(f"train configs/{name}.yaml {QUICK_TRAIN}"), prgflow(f"publish {{work}}/run {name} {ROOTS} --n 2")),
        minutes=round(hours * 60),
        source=f"configs/{name}.yaml (header), docs/training.md",
        note="the recipe's stages run in order from scratch; quick: two steps of the base run only",
    )


register(*(shipped_model(name, run_dir, hours) for name, (run_dir, hours) in SHIPPED.items()))
