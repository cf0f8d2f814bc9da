# Shipped model vanilla4-t2s2-small-half-gamma2: the half-resolution small VanillaNet4 (our SWAP
# variant, configs/vanilla4-t2s2-small-half.yaml) trained on gamma2's larger warps. Re-train with
#   prgflow train configs/vanilla4-t2s2-small-half-gamma2.yaml            (add --resume to continue)
# Curriculum: warm-started from the shipped gamma1 model, which has to exist first
# (prgflow train configs/vanilla4-t2s2-small-half.yaml, then prgflow publish).
# Trained here on the embedded corpus (train split photographs + procedural images)
# on a 2-core CPU; with a GPU, raise max_steps (the paper trained 100 COCO epochs).
arch: vanilla
size: small
warps: "Tx2,Sx2"
resolution: 64
grey: true
source: "embedded:train+procedural"
val_source: "procedural-val"
gamma: gamma2
da_strength: 0.0
batch_size: 32
lr: 0.0003
lr_schedule: cosine
warmup_steps: 100
steps_per_epoch: 500
max_steps: 14000
max_minutes: 45
early_stopping_patience: 100000
checkpoint_every: 200
log_every: 20
seed: 1
threads: 1
init_from: prgflow/pretrained/vanilla4-t2s2-small-half/model.safetensors
out_dir: runs/vanilla4-t2s2-small-half-gamma2
