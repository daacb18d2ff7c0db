# The shipped saved_models/enet.keras: ENet on CamVid at 512x256, 30 epochs, seed 0 (camvid_enet.yaml
# at the zoo's size and budget; experiments/camvid.sh trains it first: the skip-decoder navseg learns from it).
base: camvid_enet
data:
  input_size: 512x256
train:
  epochs: 30
  seed: 0
  run_dir: runs/camvid_512x256/enet
