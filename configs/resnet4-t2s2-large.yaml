# Shipped model resnet4-t2s2-large: re-train it from scratch, every stage in order, with
#   prgflow train configs/resnet4-t2s2-large.yaml
# (--resume continues after any stop; --set max_minutes=N gives each invocation a time budget),
# then ship it with: prgflow publish runs/resnet4-t2s2-large/stage-9 resnet4-t2s2-large
# Stages 5 to 9 stop each block's gradient at its input warp (detach_warps); the shipped run's first 500
# steps of stage 5 had their schedule over 7,000 steps (shortened to 4,500 on a resume); stage 7 ended at
# step 7,000 of its 10,000-step schedule (stopped for the time budget of its session). Stage 9 weighs the
# zoom's squared error 0.5x (component_loss_weights; the zoom had room to spare, the translation had not) and
# validates and keeps an average of the weights (ema_decay): the shipped weights are that average at step 8,500.
# stop_at_step: where a time budget ended that run (its learning-rate schedule spans max_steps).
# This is the recipe that made the shipped weights, on the embedded corpus (train split photographs
# + procedural images) on a 2-core CPU: the base run, then each continuation stage, warm-started from
# the previous stage's best weights (prgflow.training.recipe).
# With a GPU, raise max_steps (the paper trained 100 COCO epochs).
arch: resnet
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
max_steps: 5000
max_minutes: 0
early_stopping_patience: 1000
checkpoint_every: 100
log_every: 20
seed: 0
threads: 1
out_dir: runs/resnet4-t2s2-large
stages:
  - {lr: 0.0003, warmup_steps: 100, max_steps: 7000, early_stopping_patience: 100000}
  - {lr: 0.0002, warmup_steps: 100, max_steps: 5000, early_stopping_patience: 100000, checkpoint_every: 250, seed: 3}
  - {lr: 0.0002, warmup_steps: 100, max_steps: 7000, early_stopping_patience: 100000, checkpoint_every: 250, seed: 4}
  - {lr: 0.0002, warmup_steps: 100, max_steps: 4500, early_stopping_patience: 100000, checkpoint_every: 250, seed: 5, detach_warps: true}
  - {lr: 0.0002, warmup_steps: 100, max_steps: 8000, early_stopping_patience: 100000, checkpoint_every: 250, seed: 6, detach_warps: true, stop_at_step: 7345}
  - {lr: 0.00015, warmup_steps: 100, max_steps: 10000, early_stopping_patience: 100000, checkpoint_every: 250, seed: 7, detach_warps: true, stop_at_step: 7000}
  - {lr: 0.0001, warmup_steps: 100, max_steps: 6500, early_stopping_patience: 100000, checkpoint_every: 250, seed: 8, detach_warps: true}
  - {lr: 0.0001, warmup_steps: 100, max_steps: 9000, early_stopping_patience: 100000, checkpoint_every: 250, seed: 9, detach_warps: true, ema_decay: 0.999, component_loss_weights: [0.5, 1.0, 1.0]}
