# general_lraspp_512.yaml's recipe on the general mix less DHCN indoor (leave-one-domain-out): LR-ASPP's
# new-site estimate, and a parent for the site-adaptation measurements on DHCN (docs/reports/adaptation.md).
base: [general_lraspp_512, general_without_dhcn_data]
train:
  finetune_from: runs/general/without_dhcn/lraspp_256x128/best.keras
  run_dir: runs/general/without_dhcn/lraspp_general_512x256
