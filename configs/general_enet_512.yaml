# enet_general, step 2 (the shipped saved_models/enet_general*): general_enet.yaml's model
# fine-tuned as it is at the paper's 512x256 on the general mix, one epoch.
base: general_data
model:
  name: enet
data:
  input_size: 512x256
train:
  epochs: 1
  batch_size: 8
  learning_rate: 0.0003
  lr_schedule: cosine
  seed: 0
  finetune_from: runs/general/enet_256x128/best.keras
  run_dir: runs/general/enet_general_512x256
