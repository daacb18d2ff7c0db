# The general mix less LUMS campus: the leave-one-domain-out runs, whose models never see that
# domain and so estimate how the general recipe does on a new site. Everything else (grouping,
# balanced batches, augmentation) is general_data.yaml's.
base: general_data
data:
  dataset:
    - spec: camvid:../shared/datasets/camvid
    - spec: folder:../shared/datasets/dhcn_indoor
      name: dhcn_indoor
      ground_ids: [1]
      void_ids: [255]
