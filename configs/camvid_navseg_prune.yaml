# navseg-128 on CamVid, L1-pruned to 64 channels in stage 3 after 40 epochs, fine-tuned for 20.
model:
  name: navseg
  width: 128
data:
  dataset: camvid:../shared/datasets/camvid
  input_size: 480x352
train:
  epochs: 60
  batch_size: 8
  learning_rate: 0.002
  lr_schedule: cosine
  run_dir: runs/camvid_navseg_prune
prune:
  enabled: true
  epoch: 40
  fraction: 0.5
  stages: [stage3]
  method: l1
# navseg export --config: int8 calibrated on 200 CamVid train frames, each file checked on the 101 val frames.
export:
  calib_n: 200
  verify_n: 101
