#!/usr/bin/env bash
# navseg_general, end to end: the CamVid navseg_pruned (saved_models/navseg_pruned: navseg-128 pruned by L1
# and self-distilled on CamVid) fine-tuned on the general mix at 512x256; fp32 and int8 exports calibrated on the three
# datasets' train frames and verified on their val frames; each val split scored at its labels'
# resolution; the candidate staged in runs/zoo (python experiments/ship.py navseg_general ships it and renders
# its card and docs/reports/generalization.md). Every recipe is a config file under configs/.
#   bash experiments/general.sh
# Interrupted? Run it again: every training run resumes after its last finished epoch.
source "$(dirname "$0")/general_env.sh"
$PY -m navseg_keras.train --config configs/general_navseg_pruned.yaml
RUN=runs/general/navseg_general_512x256
data=(--calib-data "camvid:$CAMVID" --calib-data "folder:$LUMS" --calib-data "folder:$DHCN")
$PY -m navseg_keras.export --model "$RUN/best.keras" --out "$RUN/tflite" --quant fp32,int8 --calib-n 240 \
    "${data[@]}" --verify-data "camvid:$CAMVID" --verify-data "folder:$LUMS" --verify-data "folder:$DHCN" --verify-n 120
for model in "$RUN/best.keras" "$RUN/tflite/best_int8.tflite" saved_models/navseg_pruned_int8.tflite \
             saved_models/navseg128_int8.tflite saved_models/enet_int8.tflite; do
  case $model in  # the run's own files under the shipped name, as experiments/general_peers.sh names its peers'
    "$RUN"/*) name=navseg_general_$(basename "$model" | tr . _) ;;
    *) name=$(basename "$(dirname "$model")")_$(basename "$model" | tr . _) ;;
  esac
  $PY -m navseg_keras.evaluate --model "$model" --datasets-from configs/general_data.yaml --out "runs/general/eval/$name"
done
$PY experiments/stage_general.py --run "$RUN" --evals runs/general/eval --command "bash experiments/general.sh"
