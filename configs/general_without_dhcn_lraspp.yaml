# general_lraspp.yaml's recipe on the general mix less DHCN indoor (leave-one-domain-out).
base: [general_lraspp, general_without_dhcn_data]
train:
  run_dir: runs/general/without_dhcn/lraspp_256x128
