# The ENet baseline on CamVid, same data, size and budget as camvid_navseg.yaml.
model:
  name: enet
  width: 128
  activation: prelu
data:
  dataset: camvid:../shared/datasets/camvid
  input_size: 480x352
train:
  epochs: 60
  batch_size: 8
  learning_rate: 0.002
  lr_schedule: cosine
  run_dir: runs/camvid_enet
# navseg export --config: int8 calibrated on 200 CamVid train frames, each file checked on the 101 val frames.
export:
  calib_n: 200
  verify_n: 101
