# general_navseg_pruned.yaml's recipe on the general mix less LUMS campus (leave-one-domain-out).
base: [general_navseg_pruned, general_without_lums_data]
train:
  run_dir: runs/general/without_lums/navseg_general_512x256
