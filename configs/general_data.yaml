# The general mix: CamVid (city streets), LUMS campus roads and DHCN indoor floors, each with its
# own label grouping, an equal share of the batches, and its val split scored on its own every
# epoch (the best checkpoint is the best mean over the three). The general_* recipes build on it
# (base: general_data); `evaluate --datasets-from configs/general_data.yaml` scores a model on it.
# The augmentation: the robustness set (the defaults) and the camera changes a new site brings.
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
  augment:
    aspect_jitter: 0.15
    tint: 0.05
    gamma: 0.3
    vignette_probability: 0.3
    distortion_probability: 0.3
# navseg export --config: int8 calibrated on 240 train frames spread over the recipe's datasets (a
# leave-one-domain-out recipe's two: the left-out domain stays unseen), each file checked on 120 val frames.
export:
  calib_n: 240
  verify_n: 120
