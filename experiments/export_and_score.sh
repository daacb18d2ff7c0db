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
# The run's own recipe (RUN/config.yaml) says how: its export: section and its data.
$PY -m navseg_keras.export --config "$RUN/config.yaml" --model "$RUN/best.keras" --out "$RUN/tflite" \
    --calib-data "camvid:$CAMVID" --verify-data "camvid:$CAMVID"
for model in "$RUN/best.keras" "$RUN/tflite/best_int8.tflite"; do
  $PY -m navseg_keras.evaluate --model "$model" --data "camvid:$CAMVID" --config "$RUN/config.yaml" \
      --out "$RUN/eval_$(basename "$model" | tr . _)"
done
