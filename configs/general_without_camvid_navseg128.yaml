# general_navseg128.yaml's recipe on the general mix less CamVid (leave-one-domain-out).
base: [general_navseg128, general_without_camvid_data]
train:
  run_dir: runs/general/without_camvid/navseg128_256x128
