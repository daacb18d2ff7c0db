# general_navseg_pruned_512.yaml's recipe on the general mix less LUMS campus
# (leave-one-domain-out): the parent model of the site-adaptation measurements (docs/guides/adapt.md).
base: [general_navseg_pruned_512, general_without_lums_data]
train:
  finetune_from: runs/general/without_lums/navseg_pruned_256x128/best.keras
  run_dir: runs/general/without_lums/navseg_general_512x256
