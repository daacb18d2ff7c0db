# navseg_general (the shipped saved_models/navseg_general*): the general navseg-128
# (general_navseg128.yaml) pruned by L1 to 64 channels in stage 3 before any fine-tuning (the
# paper's order), then fine-tuned at 512x256 on the general mix with itself as the teacher
# (distill.teacher=before_prune), as the CamVid navseg_pruned (experiments/prune_trained.sh).
base: general_data
model:
  name: navseg
  width: 128
data:
  input_size: 512x256
train:
  epochs: 3
  batch_size: 8
  learning_rate: 0.001
  lr_schedule: cosine
  seed: 0
  init_from: runs/general/navseg128_512x256/best.keras
  run_dir: runs/general/navseg_general_512x256
prune:
  enabled: true
  epoch: 0
  fraction: 0.5
  stages: [stage3]
  method: l1
distill:
  teacher: before_prune
