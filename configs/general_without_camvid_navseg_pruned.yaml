# general_navseg_pruned.yaml's recipe on the general mix less CamVid (leave-one-domain-out).
base: [general_navseg_pruned, general_without_camvid_data]
train:
  init_from: runs/general/without_camvid/navseg128_256x128/best.keras
  run_dir: runs/general/without_camvid/navseg_pruned_256x128
