# The pruned model of general_without_camvid_navseg_pruned.yaml fine-tuned as it is at 512x256
# (leave-one-domain-out, from scratch; shipped as saved_models/navseg_general_without_camvid*).
base: general_without_camvid_data
data:
  input_size: 512x256
train:
  epochs: 1
  batch_size: 8
  learning_rate: 0.0003
  lr_schedule: cosine
  seed: 0
  finetune_from: runs/general/without_camvid/navseg_pruned_256x128/best.keras
  run_dir: runs/general/without_camvid/navseg_general_512x256
