# Self-supervised fine-tune (no labels in the loss) of the shipped resnet4-t2s2-small:
#   prgflow train configs/experiments/selfsup-finetune-resnet4-t2s2-small.yaml   (add --resume to continue)
# The committed result (docs/results/selfsup_finetune/) is regenerated, run and evaluations, by
#   prgflow report --training --only selfsup-finetune
# The run has a step budget, not a time budget, so that every machine trains the same network.
# Loss: D_SSIM(I) between W(P1, h) and P2 (paper Eq. 5), symmetric (also W(P2, h^-1) vs P1),
# averaged over a blur pyramid (sigma 0, 2, 4 px), plus a penalty outside the training range.
# The labelled validation in the log only monitors the run; the result reported in docs/findings.md
# is the last checkpoint, not the best-on-validation one.
arch: resnet
size: small
warps: "Tx2,Sx2"
grey: true
source: "embedded:train+procedural"
val_source: "procedural-val"
gamma: gamma1
da_strength: 0.0
loss: "SSIM(I)"
extra:
  self_supervised:
    symmetric: true
    blur_sigmas: [0.0, 2.0, 4.0]
    range_weight: 1.0
batch_size: 16
lr: 0.0001
lr_schedule: cosine
warmup_steps: 50
steps_per_epoch: 250
max_steps: 800
max_minutes: 0
early_stopping_patience: 1000
checkpoint_every: 100
log_every: 20
seed: 2
threads: 1
init_from: prgflow/pretrained/resnet4-t2s2-small/model.safetensors
out_dir: runs/selfsup-finetune-resnet4-t2s2-small
tensorboard: false
