# The quickstart: navseg on the built-in synthetic construction-site scenes, 7 to 11 minutes on
# 2 CPU cores. `python -m navseg_keras.train` runs it.
model:
  name: navseg
  width: 128
data:
  dataset: synthetic
  input_size: 256x128
  synthetic_train: 320
  synthetic_val: 64
  augment:
    scale_max: 1.25
train:
  epochs: 20
  batch_size: 8
  learning_rate: 0.005
  run_dir: runs/quickstart
