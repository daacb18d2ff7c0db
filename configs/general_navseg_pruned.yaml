# navseg_general (the shipped saved_models/navseg_general*): the CamVid navseg_pruned
# (saved_models/navseg_pruned: navseg-128 trained 30 epochs at 512x256 on CamVid, L1-pruned to 64
# channels in stage 3, then 20 epochs taught by itself before pruning; configs/camvid512_navseg_pruned.yaml)
# fine-tuned as it is at 512x256 on the general mix. Pruning and self-distillation come first, on
# CamVid, so the mix fine-tunes the finished pruned layout.
base: general_data
data:
  input_size: 512x256
train:
  epochs: 3
  batch_size: 8
  learning_rate: 0.0005
  lr_schedule: cosine
  seed: 0
  finetune_from: saved_models/navseg_pruned.keras
  run_dir: runs/general/navseg_general_512x256
