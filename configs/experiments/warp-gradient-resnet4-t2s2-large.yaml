# ResNet4 large for the warp-gradient split of docs/findings.md ("What the warp path carries"): the
# architecture row of the paper tables' DiffArchLarge (RGB, Tx2,Sx2, supervised L2) at their budget
# (600 steps x batch 24, Adam lr 5e-4, cosine with 60 warm-up steps, seed 0), trained twice:
#   prgflow train configs/experiments/warp-gradient-resnet4-t2s2-large.yaml --out-dir runs/wg-end-to-end
#   prgflow train configs/experiments/warp-gradient-resnet4-t2s2-large.yaml --set detach_warps=true --out-dir runs/wg-detached
# then prgflow warp-gradient RUN on each. All of it, with the shipped model beside them:
#   prgflow report --training --only warp-gradient
arch: resnet
size: large
warps: "Tx2,Sx2"
grey: false
source: "embedded:train+procedural"
gamma: gamma1
da_strength: 0.0
batch_size: 24
lr: 0.0005
lr_schedule: cosine
warmup_steps: 60
steps_per_epoch: 600
epochs: 1
max_steps: 600
max_minutes: 0
checkpoint_every: 150
log_every: 60
val_pairs: 64
seed: 0
threads: 1
out_dir: runs/wg-end-to-end
tensorboard: false
