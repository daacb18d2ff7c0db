# general_navseg128.yaml's recipe on the general mix less DHCN indoor (leave-one-domain-out).
base: [general_navseg128, general_without_dhcn_data]
train:
  run_dir: runs/general/without_dhcn/navseg128_512x256
