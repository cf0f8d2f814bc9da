# Shipped model vanilla4-t2s2-large-gamma2: re-train it from scratch, every stage in order, with
#   prgflow train configs/vanilla4-t2s2-large-gamma2.yaml
# (--resume continues after any stop; --set max_minutes=N gives each invocation a time budget),
# then ship it with: prgflow publish runs/vanilla4-t2s2-large-gamma2/stage-6 vanilla4-t2s2-large-gamma2
# Curriculum: stages 1-3 are VanillaNet4 large on gamma1 (the recipe of configs/vanilla4-t2s2-large.yaml,
# the shipped vanilla4-t2s2-large), stages 4 to 6 train it on gamma2's larger warps. Stages 2-6 stop each
# block's gradient at its input warp (detach_warps); the shipped run's first 2,750 steps of stage 2 had
# their schedule over 9,000 steps (shortened to 7,000 on a resume). Stage 6 weighs the zoom's squared
# error 3x (component_loss_weights) and validates and keeps an average of the weights (ema_decay): the
# shipped weights are that average at its best validation step, 6,500.
# This is the recipe that made the shipped weights, on the embedded corpus (train split photographs
# + procedural images) on a 2-core CPU: the base run, then each continuation stage, warm-started from
# the previous stage's best weights (prgflow.training.recipe).
# stop_at_step: where a time budget ended that run (its learning-rate schedule spans max_steps).
# With a GPU, raise max_steps (the paper trained 100 COCO epochs).
arch: vanilla
size: large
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
max_steps: 2000
max_minutes: 0
early_stopping_patience: 1000
checkpoint_every: 100
log_every: 20
seed: 0
threads: 1
stop_at_step: 1828
out_dir: runs/vanilla4-t2s2-large-gamma2
stages:
  - {lr: 0.0003, warmup_steps: 100, max_steps: 7000, early_stopping_patience: 100000, checkpoint_every: 250, seed: 8, detach_warps: true}
  - {lr: 0.0003, warmup_steps: 100, max_steps: 12000, early_stopping_patience: 100000, checkpoint_every: 250, seed: 10, detach_warps: true, stop_at_step: 11402}
  - {gamma: gamma2, lr: 0.0003, warmup_steps: 100, max_steps: 12000, early_stopping_patience: 100000, checkpoint_every: 250, seed: 12, detach_warps: true}
  - {gamma: gamma2, lr: 0.0002, warmup_steps: 100, max_steps: 10000, early_stopping_patience: 100000, checkpoint_every: 250, seed: 15, detach_warps: true}
  - {gamma: gamma2, lr: 0.0002, warmup_steps: 100, max_steps: 12000, early_stopping_patience: 100000, checkpoint_every: 250, seed: 16, detach_warps: true, ema_decay: 0.999, component_loss_weights: [3.0, 1.0, 1.0]}
