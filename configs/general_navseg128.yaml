# navseg-128 on the general mix (general_data.yaml): the CamVid navseg-128 (saved_models/navseg128,
# 30 epochs at 512x256 on CamVid) fine-tuned as it is at 512x256 on the three datasets. The
# teacher and starting point of navseg_general (general_navseg_pruned.yaml).
base: general_data
data:
  input_size: 512x256
train:
  epochs: 2
  batch_size: 8
  learning_rate: 0.0005
  lr_schedule: cosine
  seed: 0
  finetune_from: saved_models/navseg128.keras
  run_dir: runs/general/navseg128_512x256
