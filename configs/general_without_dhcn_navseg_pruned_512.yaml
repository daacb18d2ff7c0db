# general_navseg_pruned_512.yaml's recipe on the general mix less DHCN indoor
# (leave-one-domain-out): the parent model of the site-adaptation measurements (docs/guides/adapt.md).
base: [general_navseg_pruned_512, general_without_dhcn_data]
train:
  finetune_from: runs/general/without_dhcn/navseg_pruned_256x128/best.keras
  run_dir: runs/general/without_dhcn/navseg_general_512x256
