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
    # The 20-epoch demo keeps to the paper's augmentation: with the dusk, noise, blur, JPEG and
    # warp draws on, these 20 epochs score lower on the synthetic scenes; those draws are for the
    # longer schedules of the real-data configs (docs/reports/robustness.md).
    colour_temperature: 0
    dark_probability: 0
    noise_probability: 0
    blur_probability: 0
    jpeg_probability: 0
    warp_probability: 0
train:
  epochs: 20
  batch_size: 8
  learning_rate: 0.005
  run_dir: runs/quickstart
