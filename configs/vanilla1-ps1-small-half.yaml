# Shipped model vanilla1-ps1-small-half: one VanillaNet PS block (zoom and shift at once, no warp
# between blocks) under the small budget at half resolution (our SWAP variant, not in the paper:
# the pair is averaged to 64 px first). The fastest network here (docs/deployment.md).
# Re-train from scratch with
#   prgflow train configs/vanilla1-ps1-small-half.yaml            (add --resume to continue)
# Trained here on the embedded corpus (train split photographs + procedural images)
# on a 2-core CPU; with a GPU, raise max_steps (the paper trained 100 COCO epochs).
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
max_steps: 20000
max_minutes: 35
early_stopping_patience: 100000
checkpoint_every: 200
log_every: 20
seed: 0
threads: 1
out_dir: runs/vanilla1-ps1-small-half
