#!/usr/bin/env bash
# One run's best.keras exported to fp32 and int8 .tflite (int8 calibrated on 200 CamVid train
# frames; both verified against Keras on the 101 val frames), then the .keras and the int8 file
# scored on CamVid val at the labels' resolution: the step every experiments/*.sh run ends with.
#   bash experiments/export_and_score.sh RUN_DIR [CAMVID]
set -euo pipefail
cd "$(dirname "$0")/.."
RUN=$1
CAMVID=${2:-${CAMVID:-../shared/datasets/camvid}}
PY=${PY:-.venv/bin/python}
$PY -m navseg_keras.export --model "$RUN/best.keras" --out "$RUN/tflite" --quant fp32,int8 \
    --calib-data "camvid:$CAMVID" --calib-n 200 --verify-data "camvid:$CAMVID" --verify-split val --verify-n 101
for model in "$RUN/best.keras" "$RUN/tflite/best_int8.tflite"; do
  $PY -m navseg_keras.evaluate --model "$model" --data "camvid:$CAMVID" --split val \
      --out "$RUN/eval_$(basename "$model" | tr . _)"
done
