# navseg-128 on the general mix: CamVid (city streets), LUMS campus roads and DHCN indoor floors,
# each an equal share of the batches and scored on its own val split every epoch; the best
# checkpoint is the best mean over the three. Trained at 256x128 (the model is fully
# convolutional); configs/general_navseg128_512.yaml fine-tunes it at 512x256.
model:
  name: navseg
  width: 128
data:
  dataset:
    - spec: camvid:../shared/datasets/camvid
    - spec: folder:../shared/datasets/lums_campus
      name: lums_campus
      ground_ids: [1]
    - spec: folder:../shared/datasets/dhcn_indoor
      name: dhcn_indoor
      ground_ids: [1]
      void_ids: [255]
  mix: balanced
  input_size: 256x128
  augment:  # the robustness augmentation (the defaults) and the camera changes a new site brings
    aspect_jitter: 0.15
    tint: 0.05
    gamma: 0.3
    vignette_probability: 0.3
    distortion_probability: 0.3
train:
  epochs: 30
  batch_size: 8
  learning_rate: 0.002
  lr_schedule: cosine
  seed: 0
  run_dir: runs/general/navseg128_256x128
