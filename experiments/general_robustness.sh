#!/usr/bin/env bash
# The general models under corruption (docs/reports/robustness.md, "The general models"): navseg_general
# against the unpruned navseg-128 it was pruned from (saved_models/navseg128, CamVid), that navseg-128
# given navseg_general's mix fine-tuning (configs/general_navseg128.yaml, trained here when runs/ lacks
# it; shipped as saved_models/navseg128_general), and lraspp_general; severities 1-3 on 50 CamVid val
# frames, int8, one thread.
#   bash experiments/general_robustness.sh
# Interrupted? Run it again: the training resumes, and a finished export or benchmark is not redone.
source "$(dirname "$0")/general_env.sh"
RUN=runs/general/navseg128_512x256
$PY -m navseg_keras.train --config configs/general_navseg128.yaml
[ -f $RUN/tflite/best_int8.tflite ] || \
  $PY -m navseg_keras.export --model $RUN/best.keras --out $RUN/tflite --quant int8 --calib-n 240 \
      --calib-data "camvid:$CAMVID" --calib-data "folder:$LUMS" --calib-data "folder:$DHCN" \
      --verify-data "camvid:$CAMVID" --verify-n 120
[ -f runs/robustness_general/robustness.json ] || \
  $PY -m navseg_keras.robustness --model saved_models/navseg128_int8.tflite --model $RUN/tflite/best_int8.tflite \
      --model saved_models/navseg_general_int8.tflite --model saved_models/lraspp_general_int8.tflite \
      --data "camvid:$CAMVID" --split val --images 50 --corruptions all --severities 1-3 \
      --out runs/robustness_general --threads 1
for model in $RUN/best.keras $RUN/tflite/best_int8.tflite; do
  out=runs/general/eval/navseg128_general_$(basename "$model" | tr . _)
  [ -f "$out/report.json" ] || $PY -m navseg_keras.evaluate --model "$model" --datasets-from configs/general_data.yaml --out "$out"
done
$PY experiments/general_report.py --run $RUN --evals runs/general/eval --command "bash experiments/general_robustness.sh" --control
