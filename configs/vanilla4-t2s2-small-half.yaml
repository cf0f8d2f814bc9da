# Shipped model vanilla4-t2s2-small-half: re-train it from scratch, every stage in order, with
#   prgflow train configs/vanilla4-t2s2-small-half.yaml
# (--resume continues after any stop; --set max_minutes=N gives each invocation a time budget),
# then ship it with: prgflow publish runs/vanilla4-t2s2-small-half vanilla4-t2s2-small-half
# VanillaNet4 (Tx2,Sx2) under the small budget at half resolution (our SWAP variant, not in the
# paper: the pair is averaged to 64 px first, and the blocks and the warps between them work at
# 64 px; a third of the full-resolution small model's FLOPs).
# This is the recipe that made the shipped weights, on the embedded corpus (train split photographs
# + procedural images) on a 2-core CPU: the base run.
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
out_dir: runs/vanilla4-t2s2-small-half
