# navseg_general, step 2 (the shipped saved_models/navseg_general*): the pruned general model of
# general_navseg_pruned.yaml fine-tuned as it is at the paper's 512x256 on the general mix.
base: general_data
data:
  input_size: 512x256
train:
  epochs: 1
  batch_size: 8
  learning_rate: 0.0003
  lr_schedule: cosine
  seed: 0
  finetune_from: runs/general/navseg_pruned_256x128/best.keras
  run_dir: runs/general/navseg_general_512x256
