# The shipped saved_models/navseg_pruned.keras: the finished navseg-128 (camvid512_navseg128.yaml,
# shipped as saved_models/navseg128.keras) L1-pruned to 64 channels in stage 3 before any
# fine-tuning, then fine-tuned for 20 epochs with the model before pruning as its teacher
# (experiments/prune_trained.sh runs it, then exports and scores it).
base: camvid_navseg_prune
data:
  input_size: 512x256
train:
  epochs: 20
  seed: 0
  init_from: saved_models/navseg128.keras
  run_dir: runs/camvid_512x256/navseg_pruned_from_trained_augmented
prune:
  epoch: 0
distill:
  teacher: before_prune
  teacher_sees: augmented
