# navseg v2 (navseg_keras/model/navseg_v2.py) on the general mix (general_data.yaml), trained at
# 256x128 from scratch for 12 epochs (the peers' schedule); general_navseg_v2_512.yaml fine-tunes it at 512x256 (the
# shipped saved_models/navseg_v2_general*).
base: general_data
model:
  name: navseg_v2
data:
  input_size: 256x128
train:
  epochs: 12
  batch_size: 8
  learning_rate: 0.002
  lr_schedule: cosine
  seed: 0
  run_dir: runs/general/navseg_v2_256x128
