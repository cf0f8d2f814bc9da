# Shipped model vanilla4-t2s2-small-half-gamma2: re-train it from scratch, every stage in order, with
#   prgflow train configs/vanilla4-t2s2-small-half-gamma2.yaml
# (--resume continues after any stop; --set max_minutes=N gives each invocation a time budget),
# then ship it with: prgflow publish runs/vanilla4-t2s2-small-half-gamma2/stage-4 vanilla4-t2s2-small-half-gamma2
# Curriculum: stage 1 is the half-resolution VanillaNet4 small on gamma1
# (configs/vanilla4-t2s2-small-half.yaml), stages 2-4 train it on gamma2's larger warps (stage 4 with
# each block's gradient stopped at its input warp, detach_warps).
# This is the recipe that made the shipped weights, on the embedded corpus (train split photographs
# + procedural images) on a 2-core CPU: the base run, then each continuation stage, warm-started from
# the previous stage's best weights (prgflow.training.recipe).
# stop_at_step: where a time budget ended that run (its learning-rate schedule spans max_steps).
# With a GPU, raise max_steps (the paper trained 100 COCO epochs).
arch: vanilla
size: small
warps: "Tx2,Sx2"
resolution: 64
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
max_steps: 36000
max_minutes: 0
early_stopping_patience: 100000
checkpoint_every: 200
log_every: 20
seed: 0
threads: 1
stop_at_step: 35592
out_dir: runs/vanilla4-t2s2-small-half-gamma2
stages:
  - {gamma: gamma2, lr: 0.0003, warmup_steps: 100, max_steps: 14000, early_stopping_patience: 100000, checkpoint_every: 200, seed: 1}
  - {gamma: gamma2, lr: 0.0002, warmup_steps: 100, max_steps: 24000, early_stopping_patience: 100000, checkpoint_every: 500, seed: 7}
  - {gamma: gamma2, lr: 0.0003, warmup_steps: 100, max_steps: 14000, early_stopping_patience: 100000, checkpoint_every: 500, seed: 9, detach_warps: true}
