#!/usr/bin/env bash
# Leave-one-domain-out: the navseg_general recipe (experiments/general.sh) trained on two of the three
# datasets, then every model scored on all three val splits (the left-out one is the estimate of a
# new site), shipped as saved_models/navseg_general_without_<domain> and tabled in docs/reports/generalization.md. Domains to leave out as arguments, in order (default: dhcn lums camvid):
#   bash experiments/general_loo.sh dhcn
#   MODEL=lraspp bash experiments/general_loo.sh dhcn   # LR-ASPP's recipe (configs/general_without_dhcn_lraspp*.yaml),
#                                                      # shipped as saved_models/lraspp_general_without_dhcn
# Interrupted? Run it again: every training run resumes after its last finished epoch, and a
# finished evaluation is not redone.
source "$(dirname "$0")/general_env.sh"
MODEL=${MODEL:-navseg}
case $MODEL in
  navseg) steps=(navseg_pruned) run=navseg_general_512x256 tag= prefix= ;;
  lraspp) steps=(lraspp lraspp_512) run=lraspp_general_512x256 tag=lraspp_ prefix="MODEL=lraspp " ;;
  *) echo "error: MODEL=$MODEL: expected navseg or lraspp" >&2; exit 2 ;;
esac
domains=("$@"); [ $# -gt 0 ] || domains=(dhcn lums camvid)
for left_out in "${domains[@]}"; do
  # Without CamVid the recipe cannot start from the CamVid navseg_pruned: that row trains from scratch
  # (configs/general_without_camvid_navseg*.yaml): navseg-128 at 256x128, pruned, then 512x256.
  row_steps=("${steps[@]}"); [ "$MODEL.$left_out" != navseg.camvid ] || row_steps=(navseg128 navseg_pruned navseg_pruned_512)
  for step in "${row_steps[@]}"; do
    config=configs/general_without_${left_out}_$step.yaml
    [ -f "$config" ] || { echo "error: no $config (MODEL=$MODEL without $left_out)" >&2; exit 2; }
    $PY -m navseg_keras.train --config "$config"
  done
  RUN=runs/general/without_$left_out/$run
  # Calibrated on the two datasets it learned from (the recipe's own data): the left-out domain stays unseen.
  export_and_score "$config" "$RUN" "${tag}without_$left_out"
  # stages runs/zoo/{lraspp_,navseg_}general_without_$left_out* with its zoo entry (experiments/ship.py ships it and renders its card and docs/reports/generalization.md)
  $PY experiments/stage_general.py --run "$RUN" --evals runs/general/eval \
      --command "${prefix}bash experiments/general_loo.sh $left_out" --left-out "$left_out" --model "$MODEL"
done
