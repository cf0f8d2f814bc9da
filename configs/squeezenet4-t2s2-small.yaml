# SqueezeNet4 small, NOT shipped (it does not train with this recipe, before or after the fire
# module's stride fix; records in docs/results/not_shipped/squeezenet4-t2s2-small*/). Train from scratch with
#   prgflow train configs/squeezenet4-t2s2-small.yaml            (add --resume to continue)
# Trained here on the embedded corpus (train split photographs + procedural images)
# on a 2-core CPU; with a GPU, raise max_steps (the paper trained 100 COCO epochs).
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
max_steps: 14000
max_minutes: 110
early_stopping_patience: 1000
checkpoint_every: 100
log_every: 20
seed: 0
threads: 1
out_dir: runs/squeezenet4-t2s2-small
