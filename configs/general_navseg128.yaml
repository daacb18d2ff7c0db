# The unpruned CamVid navseg-128 (saved_models/navseg128) given navseg_general's mix fine-tuning
# (general_navseg_pruned.yaml, the same schedule): the control that shows what pruning costs on the
# mix (experiments/general_robustness.sh; shipped as saved_models/navseg128_general).
base: general_navseg_pruned
train:
  finetune_from: saved_models/navseg128.keras
  run_dir: runs/general/navseg128_512x256
