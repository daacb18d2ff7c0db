#!/usr/bin/env bash
# The general models under corruption (severities 1-3; the page docs/reports/robustness.md is written by
# experiments/robustness_zoo.py, which scores the shipped files at every severity): navseg_general
# against the unpruned navseg-128 it was pruned from (saved_models/navseg128, CamVid), that navseg-128
# given navseg_general's mix fine-tuning (configs/general_navseg128.yaml, trained here when runs/ lacks
# it; shipped as saved_models/navseg128_general), and lraspp_general; severities 1-3 on 50 CamVid val
# frames, int8, one thread.
#   bash experiments/general_robustness.sh
# Interrupted? Run it again: the training resumes, and an export, benchmark or evaluation made from the
# same files (their SHA-256, navseg_keras.lite.core.provenance) is not redone; a changed input redoes it.
source "$(dirname "$0")/general_env.sh"
RUN=runs/general/navseg128_512x256
$PY -m navseg_keras.train --config configs/general_navseg128.yaml
fresh() { $PY -m navseg_keras.lite.core.provenance "$@"; }  # check OUTPUT INPUTS... / record OUTPUT INPUTS...
fresh check $RUN/tflite/best_int8.tflite $RUN/best.keras || {
  $PY -m navseg_keras.export --config general_navseg128 --set export.quant=int8 &&
    fresh record $RUN/tflite/best_int8.tflite $RUN/best.keras; }
models=(saved_models/navseg128_int8.tflite $RUN/tflite/best_int8.tflite saved_models/navseg_general_int8.tflite
        saved_models/lraspp_general_int8.tflite)
fresh check runs/robustness_general/robustness.json "${models[@]}" || {
  $PY -m navseg_keras.robustness "${models[@]/#/--model=}" \
      --data "camvid:$CAMVID" --split val --images 50 --corruptions all --severities 1-3 \
      --out runs/robustness_general --threads 1 && fresh record runs/robustness_general/robustness.json "${models[@]}"; }
for model in $RUN/best.keras $RUN/tflite/best_int8.tflite; do
  out=runs/general/eval/navseg128_general_$(basename "$model" | tr . _)
  fresh check "$out/report.json" "$model" configs/general_data.yaml || {
    $PY -m navseg_keras.evaluate --model "$model" --config general_data --out "$out" &&
      fresh record "$out/report.json" "$model" configs/general_data.yaml; }
done
$PY experiments/stage_general.py --run $RUN --evals runs/general/eval --command "bash experiments/general_robustness.sh" --control
