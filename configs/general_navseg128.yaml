# navseg-128 on the general mix (general_data.yaml), trained at 256x128: the model is fully
# convolutional, and 256x128 steps cost half of 512x256's here. The teacher and starting point
# of navseg_general (general_navseg_pruned.yaml).
base: general_data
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
  run_dir: runs/general/navseg128_256x128
