# navseg-128 on Cityscapes fine annotations (pretraining, as the paper did before its own data).
# Ground: road, sidewalk, parking, rail track, ground, terrain (navseg_keras/lite/core/labels.py).
model:
  name: navseg
  width: 128
data:
  dataset: cityscapes:data/cityscapes
  input_size: 512x256
train:
  epochs: 40
  batch_size: 8
  learning_rate: 0.002
  run_dir: runs/cityscapes_navseg
