# Shipped model vanilla1-ps1-small-half: re-train it from scratch with
#   prgflow train configs/vanilla1-ps1-small-half.yaml
# (--resume continues after any stop; --set max_minutes=N gives each invocation a time budget),
# then ship it with: prgflow publish runs/vanilla1-ps1-small-half vanilla1-ps1-small-half
# VanillaNet1 (PSx1: one block that regresses zoom and shift together) under the small budget at half
# resolution: the fastest stack this project ships, for the boards where a frame period is a few hundred
# microseconds (docs/deployment.md); less accurate than the 4-block small-half (docs/models/).
# The recipe of vanilla4-t2s2-small-half with one PS block, on the embedded corpus (train split
# photographs + procedural images) on a 2-core CPU, one thread.
# With a GPU, raise max_steps (the paper trained 100 COCO epochs).
arch: vanilla
size: small
warps: "PSx1"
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
out_dir: runs/vanilla1-ps1-small-half
