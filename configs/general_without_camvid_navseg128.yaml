# navseg-128 on the general mix less CamVid (leave-one-domain-out), from scratch: the general recipe
# (general_navseg128.yaml) starts from the CamVid navseg-128, which would leak the left-out domain.
# So this row keeps the from-scratch schedule: 12 epochs at 256x128 here, pruned and self-distilled
# 3 epochs at 256x128 (general_without_camvid_navseg_pruned.yaml), one epoch at 512x256
# (general_without_camvid_navseg_pruned_512.yaml).
base: general_without_camvid_data
model:
  name: navseg
  width: 128
  activation: relu
data:
  input_size: 256x128
train:
  epochs: 12
  batch_size: 8
  learning_rate: 0.002
  lr_schedule: cosine
  seed: 0
  run_dir: runs/general/without_camvid/navseg128_256x128
