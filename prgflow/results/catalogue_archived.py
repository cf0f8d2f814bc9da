"""Archived entries: result files whose inputs no longer exist in this tree, so no command here regenerates them.

They are measured evidence the docs cite (weights since replaced, code since fixed, a run a time
budget or a person stopped).  ``prgflow report --check`` lists them as not current; the issue's
"no superseded files in docs/results" asks for each to be re-measured with the current inputs (a
new entry) or removed together with the sentences that cite it.
"""

from __future__ import annotations

from prgflow.results.entry import Entry, results
from prgflow.results.registry import register

NOT_SHIPPED = "not_shipped/squeezenet4-t2s2-small"

register(
    Entry(
        name="warp-gradient-resnet4-t2s2-large", kind="archived",
        summary="the training gradient of ResNet4 large split into own loss, composition and warp path (24k, 28.5k steps)",
        outputs=results("detach_warps/warp_gradient_resnet4-t2s2-large_24k.json",
                        "detach_warps/warp_gradient_resnet4-t2s2-large_28k.json"),
        recorded="prgflow warp-gradient FOLDER --json PATH (FOLDER: the weights and config.json of commit 915e6fa, "
                 "and of the 28,500-step weights after it)",
        source="docs/findings.md (\"What the warp path carries\")",
        note="measured on weights that are no longer shipped (git history holds them)",
    ),
    Entry(
        name="detach-warps-no-detach-run", kind="archived",
        summary="the continuation of the 24,000-step ResNet4 large without detach_warps (the A/B of docs/findings.md)",
        outputs=results("detach_warps/resnet4-t2s2-large_from24k_no_detach.csv",
                        "detach_warps/resnet4-t2s2-large_from24k_no_detach.config.json"),
        recorded="prgflow train with the committed config (out_dir runs/cont8-resnet4-t2s2-large), stopped at step 2,660; "
                 "the files are that run's train_log.csv and config.json",
        source="docs/findings.md (\"Training the stack\")",
        note="its init_from weights (24,000 steps, commit 915e6fa) are no longer shipped",
    ),
    Entry(
        name="selfsup-finetune", kind="archived",
        summary="self-supervised fine-tune of resnet4-t2s2-small: training log, evaluation before and after",
        outputs=results("selfsup_finetune/train_log.csv", "selfsup_finetune/eval_init.json",
                        "selfsup_finetune/eval_last_checkpoint.json"),
        recorded="prgflow train configs/experiments/selfsup-finetune-resnet4-t2s2-small.yaml; "
                 "prgflow eval runs/selfsup-finetune-resnet4-t2s2-small/ckpt-00001170.safetensors --n 1000",
        source="docs/findings.md (item 4), configs/experiments/selfsup-finetune-resnet4-t2s2-small.yaml",
        note="started from the resnet4-t2s2-small shipped at commit 79d267c, replaced twice since (eval_init.json is that "
             "model's published eval.json of then); the evaluated checkpoint is where a 45-minute budget stopped the run",
    ),
    Entry(
        name="not-shipped-squeezenet4-t2s2-small", kind="archived",
        summary="SqueezeNet4 small trained before the fire-module stride fix: did not learn its translation",
        outputs=results(*(f"{NOT_SHIPPED}/{f}" for f in ("config.json", "eval.json", "train_log.csv", "training_curve.png"))),
        recorded="prgflow train with the committed config.json, then prgflow publish (code before the stride fix)",
        source="docs/findings.md (\"Architectures\")",
        note="the fire module's stride has been fixed since (prgflow/models/blocks/squeezenet.py): the same command "
             "now trains a different network",
    ),
    Entry(
        name="not-shipped-squeezenet4-t2s2-small-fixed-stride", kind="archived",
        summary="SqueezeNet4 small with the stride fix, without detach_warps: did not learn in 2,118 steps",
        outputs=results(*(f"{NOT_SHIPPED}-fixed-stride/{f}" for f in ("config.json", "train_log.csv", "training_curve.png"))),
        pages=results(f"{NOT_SHIPPED}-fixed-stride/NOTE.md"),
        recorded="prgflow train configs/squeezenet4-t2s2-small.yaml --out-dir runs/squeezenet4-t2s2-small-v2 --set lr=0.0002 "
                 "--set grad_clip=1.0 --set max_steps=8000 --set max_minutes=98 --set early_stopping_patience=100000 "
                 "--set checkpoint_every=250 (NOTE.md), stopped by hand at step 2,118",
        source=f"docs/results/{NOT_SHIPPED}-fixed-stride/NOTE.md",
        note="configs/squeezenet4-t2s2-small.yaml has changed since (detach_warps, stages): the recorded command now "
             "trains the shipped recipe instead",
    ),
)
