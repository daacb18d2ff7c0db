# general_navseg128.yaml's recipe on the general mix less LUMS campus (leave-one-domain-out).
base: [general_navseg128, general_without_lums_data]
train:
  run_dir: runs/general/without_lums/navseg128_512x256
