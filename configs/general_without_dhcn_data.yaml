# The general mix less DHCN indoor: the leave-one-domain-out runs, whose models never see that
# domain and so estimate how the general recipe does on a new site. Everything else (grouping,
# balanced batches, augmentation) is general_data.yaml's.
base: general_data
data:
  dataset:
    - spec: camvid:../shared/datasets/camvid
    - spec: folder:../shared/datasets/lums_campus
      name: lums_campus
      ground_ids: [1]
