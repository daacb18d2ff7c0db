# general_without_camvid_navseg128.yaml's model pruned by L1 to 64 channels in stage 3, then
# fine-tuned at 256x128 with itself as the teacher (leave-one-domain-out, from scratch).
base: general_without_camvid_data
model:
  name: navseg
  width: 128
data:
  input_size: 256x128
train:
  epochs: 3
  batch_size: 8
  learning_rate: 0.001
  lr_schedule: cosine
  seed: 0
  init_from: runs/general/without_camvid/navseg128_256x128/best.keras
  run_dir: runs/general/without_camvid/navseg_pruned_256x128
prune:
  enabled: true
  epoch: 0
  fraction: 0.5
  stages: [stage3]
  method: l1
distill:
  teacher: before_prune
