# general_navseg_pruned.yaml's recipe on the general mix less DHCN indoor (leave-one-domain-out).
base: [general_navseg_pruned, general_without_dhcn_data]
train:
  run_dir: runs/general/without_dhcn/navseg_general_512x256
