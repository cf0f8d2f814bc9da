# Shipped model squeezenet4-t2s2-small: re-train it from scratch, every stage in order, with
#   prgflow train configs/squeezenet4-t2s2-small.yaml
# (--resume continues after any stop; --set max_minutes=N gives each invocation a time budget),
# then ship it with: prgflow publish runs/squeezenet4-t2s2-small/stage-4 squeezenet4-t2s2-small
# Each block's gradient stops at its input warp (detach_warps): without it this stack did not learn
# its translation (docs/results/not_shipped/); the shipped run's first 1,500 steps had their schedule
# over 10,000 steps (shortened to 7,000 on a resume).
# This is the recipe that made the shipped weights, on the embedded corpus (train split photographs
# + procedural images) on a 2-core CPU: the base run, then each continuation stage, warm-started from
# the previous stage's best weights (prgflow.training.recipe).
# stop_at_step: where a time budget ended that run (its learning-rate schedule spans max_steps).
# With a GPU, raise max_steps (the paper trained 100 COCO epochs).
arch: squeezenet
size: small
warps: "Tx2,Sx2"
grey: true
source: "embedded:train+procedural"
val_source: "procedural-val"
gamma: gamma1
da_strength: 0.0
batch_size: 32
lr: 0.0005
lr_schedule: cosine
warmup_steps: 300
steps_per_epoch: 500
max_steps: 7000
max_minutes: 0
early_stopping_patience: 100000
checkpoint_every: 250
log_every: 20
seed: 8
threads: 1
grad_clip: 1.0
detach_warps: true
out_dir: runs/squeezenet4-t2s2-small
stages:
  - {lr: 0.0004, warmup_steps: 100, max_steps: 11000, seed: 11, stop_at_step: 10909}
  - {lr: 0.0003, warmup_steps: 100, max_steps: 12000, early_stopping_patience: 100000, checkpoint_every: 250, seed: 13, grad_clip: 1.0, detach_warps: true}
  - {lr: 0.00025, warmup_steps: 100, max_steps: 10000, early_stopping_patience: 100000, checkpoint_every: 250, seed: 14, grad_clip: 1.0, detach_warps: true}
