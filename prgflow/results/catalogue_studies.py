"""Training studies: short runs that answer one question of docs/findings.md (they train, so ``--training`` only).

- ``detach-warps-architectures``: the paper's two architecture tables at the paper-tables budget with
  each block's gradient stopped at its input warp, the A/B against ``DiffArchLarge`` / ``DiffArchSmall``
  (same steps, batch, learning rate, seed and photographs; only ``--detach-warps`` differs).
- ``warp-gradient``: the gradient of ResNet4 large split into its own loss, the composition path and
  the warp path, on a run trained end to end, its twin trained with ``detach_warps``, and the shipped model.
- ``selfsup-finetune``: the shipped ``resnet4-t2s2-small`` fine-tuned with the self-supervised loss, and
  the frozen sets before and after.
"""

from __future__ import annotations

from prgflow.results.catalogue_benchmarks import EXPERIMENTS
from prgflow.results.entry import Copy, Entry, prgflow, results
from prgflow.results.registry import register

R = "{out}/docs/results"
DETACH = f"{R}/detach_warps"
ARCH_TABLES = ("DiffArchLarge", "DiffArchSmall")
WARP_GRADIENT_CONFIG = "configs/experiments/warp-gradient-resnet4-t2s2-large.yaml"
SELFSUP_CONFIG = "configs/experiments/selfsup-finetune-resnet4-t2s2-small.yaml"
SELFSUP_STEPS = 800  # the config's max_steps: the evaluated checkpoint is the last one
QUIET = "--no-progress"


def detached_tables(steps: int, batch: int, pairs: int, runs: str) -> tuple:
    return tuple(prgflow(EXPERIMENTS.format(table=t, steps=steps, batch=batch, pairs=pairs, runs=runs, results=DETACH)
                         + " --detach-warps") for t in ARCH_TABLES)


def warp_gradient_steps(quick: bool) -> tuple:
    train = "--set max_steps=2 --set val_pairs=4 --set log_every=1 --set checkpoint_every=1" if quick else ""
    batches = " --batches 1 --batch-size 2" if quick else ""
    steps = []
    for run, detach in (("end_to_end", ""), ("detached", " --set detach_warps=true")):
        steps.append(prgflow(f"train {WARP_GRADIENT_CONFIG}{detach} {train} --out-dir {{work}}/{run} {QUIET}"))
        steps.append(prgflow(f"warp-gradient {{work}}/{run}{batches} --json {DETACH}/warp_gradient_{run}.json"))
    steps.append(prgflow(f"warp-gradient resnet4-t2s2-large{batches} --json {DETACH}/warp_gradient_shipped.json"))
    return tuple(steps)


def selfsup_steps(quick: bool) -> tuple:
    last = 2 if quick else SELFSUP_STEPS
    train = " --set max_steps=2 --set val_pairs=4 --set log_every=1 --set checkpoint_every=1" if quick else ""
    n = 2 if quick else 1000
    out = f"{R}/selfsup_finetune"
    return (
        prgflow(f"train {SELFSUP_CONFIG}{train} --out-dir {{work}}/run {QUIET}"),
        prgflow(f"eval resnet4-t2s2-small --no-presmooth --n {n} --json {out}/eval_init.json"),
        prgflow(f"eval {{work}}/run/ckpt-{last:08d}.safetensors --no-presmooth --n {n} --json {out}/eval_last_checkpoint.json"),
        Copy("{work}/run/train_log.csv", "docs/results/selfsup_finetune/train_log.csv"),
    )


register(
    Entry(
        name="detach-warps-architectures", kind="training",
        summary="DiffArchLarge and DiffArchSmall trained with detach_warps at the paper-tables budget (10 runs of 600 steps)",
        outputs=results(*(f"detach_warps/{t}.{ext}" for t in ARCH_TABLES for ext in ("md", "csv"))),
        steps=detached_tables(600, 24, 200, "runs/experiments"),
        quick=detached_tables(1, 2, 2, "{work}/runs"),
        minutes=60,
        source="docs/findings.md (\"Training the stack\")",
        note="the runs are cached in runs/experiments beside the paper tables' (detach_warps is part of each run's hash)",
    ),
    Entry(
        name="warp-gradient", kind="training",
        summary="the gradient of ResNet4 large split into own loss, composition and warp path: trained end to end, "
                "trained with detach_warps (600 steps each), and the shipped model",
        outputs=results(*(f"detach_warps/warp_gradient_{r}.json" for r in ("end_to_end", "detached", "shipped"))),
        steps=warp_gradient_steps(quick=False), quick=warp_gradient_steps(quick=True),
        weights=("resnet4-t2s2-large",), minutes=20,
        source=f"docs/findings.md (\"What the warp path carries\"), {WARP_GRADIENT_CONFIG}",
    ),
    Entry(
        name="selfsup-finetune", kind="training",
        summary="self-supervised fine-tune of the shipped resnet4-t2s2-small: training log, frozen sets before and after",
        outputs=results("selfsup_finetune/train_log.csv", "selfsup_finetune/eval_init.json",
                        "selfsup_finetune/eval_last_checkpoint.json"),
        steps=selfsup_steps(quick=False), quick=selfsup_steps(quick=True),
        weights=("resnet4-t2s2-small",), minutes=40,
        source=f"docs/findings.md (item 4), {SELFSUP_CONFIG}",
        note="both evaluations measure the networks as trained (--no-presmooth); the evaluated checkpoint is the last",
    ),
)
