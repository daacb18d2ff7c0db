# The shipped saved_models/navseg128.keras: the paper's Table 1 network on CamVid at 512x256,
# 30 epochs, seed 0 (camvid_navseg.yaml at the zoo's size and budget). The start of navseg_pruned.
base: camvid_navseg
data:
  input_size: 512x256
train:
  epochs: 30
  seed: 0
  run_dir: runs/camvid_512x256/navseg128
