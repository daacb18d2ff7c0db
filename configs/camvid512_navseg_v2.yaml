# navseg v2 (navseg_keras/model/navseg_v2.py) on the zoo's CamVid recipe: 512x256, 30 epochs, seed 0,
# the same data, augmentation and optimizer as the peers of experiments/peers.sh, so that
# bench/pareto.py compares like with like.
base: camvid_navseg
model:
  name: navseg_v2
data:
  input_size: 512x256
train:
  epochs: 30
  seed: 0
  run_dir: runs/camvid_512x256/navseg_v2
