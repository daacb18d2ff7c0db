# Candidate for a stronger zero-shot navseg_general (issue 50, part 3): the without-DHCN recipe with
# colour-blind cues (hue turns, grey frames), wider zooms and stronger photometric draws, and twice
# the epochs. DHCN indoor stays unseen: its val split is the new-site score, never the checkpoint pick.
base: general_without_dhcn_navseg_pruned
data:
  augment:
    scale_max: 2.0
    brightness: 0.3
    contrast: 0.35
    saturation: 0.5
    hue: 0.15
    grayscale_probability: 0.2
    blur_probability: 0.3
train:
  epochs: 6
  run_dir: runs/general/without_dhcn/navseg_general_strong
