# ENet (the paper's baseline) on the general mix (general_data.yaml), trained from scratch at 256x128 for 12 epochs (the peers'
# schedule); general_enet_512.yaml fine-tunes it at 512x256 (the shipped saved_models/enet_general*).
base: general_data
model:
  name: enet
data:
  input_size: 256x128
train:
  epochs: 12
  batch_size: 8
  learning_rate: 0.002
  lr_schedule: cosine
  seed: 0
  run_dir: runs/general/enet_256x128
