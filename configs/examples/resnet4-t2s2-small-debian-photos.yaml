# Example (not a shipped recipe): resnet4-t2s2-small trained on real photographs that Debian packages
# install, mixed with procedural images, and validated on the photographs of their fixed val split.
# Install the photographs first (Debian 12 / bookworm; docs/data.md, "Photographs from Debian packages"):
#   apt-get install --no-install-recommends lomiri-wallpapers-16.04 lomiri-wallpapers-20.04 mate-backgrounds plasma-workspace-wallpapers
# then train with
#   prgflow train configs/examples/resnet4-t2s2-small-debian-photos.yaml
# Without the packages, the run stops at once with that install command; the shipped configs
# (configs/*.yaml, source embedded:train+procedural) need nothing installed.
# The val split holds 5 photographs (val_pairs pairs are cut from them), so early stopping on it is noisy:
# the patience below is generous. Never add Debian's opencv-doc images here: they are held out.
arch: resnet
size: small
warps: "Tx2,Sx2"
grey: true
source: "debian-photos:train+procedural"
val_source: "debian-photos:val"
val_pairs: 256
gamma: gamma1
da_strength: 0.0
batch_size: 32
lr: 0.0005
lr_schedule: cosine
warmup_steps: 300
steps_per_epoch: 500
max_steps: 3000
max_minutes: 0
early_stopping_patience: 1000
checkpoint_every: 100
log_every: 20
seed: 0
threads: 1
out_dir: runs/examples/resnet4-t2s2-small-debian-photos
