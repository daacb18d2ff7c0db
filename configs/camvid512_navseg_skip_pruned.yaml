# The shipped saved_models/navseg_skip_pruned.keras: navseg-128 with the additive skip decoder
# (not the paper's), pruned by L1 to 64 channels in stage 3 after 10 of 30 epochs, and taught by
# ENet (camvid512_enet.yaml's run) while fine-tuning; 512x256, seed 0 (experiments/camvid.sh).
base: camvid_navseg_prune
model:
  decoder: skip
data:
  input_size: 512x256
train:
  epochs: 30
  seed: 0
  run_dir: runs/camvid_512x256/navseg_skip_pruned
prune:
  epoch: 10
distill:
  teacher: runs/camvid_512x256/enet/best.keras
