#!/usr/bin/env bash
# The shipped models scored on the three val splits (evaluate --datasets-from configs/general_data.yaml),
# into the runs/general/eval folders that experiments/stage_general.py reads, where they are missing
# (runs/ is scratch: a new checkout has none). The same files experiments/general.sh and
# general_loo.sh evaluate, from saved_models/ instead of their run folders.
#   bash experiments/general_shipped_evals.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
EVALS=runs/general/eval
# shipped file : the folder its run's script names
for pair in enet_int8.tflite:saved_models_enet_int8_tflite navseg128_int8.tflite:saved_models_navseg128_int8_tflite \
            navseg_pruned_int8.tflite:saved_models_navseg_pruned_int8_tflite \
            navseg_general.keras:navseg_general_best_keras navseg_general_int8.tflite:navseg_general_best_int8_tflite \
            navseg_general_without_dhcn.keras:without_dhcn_best_keras \
            navseg_general_without_dhcn_int8.tflite:without_dhcn_best_int8_tflite; do
  model=saved_models/${pair%%:*} out=$EVALS/${pair#*:}
  [ -f "$out/report.json" ] || $PY -m navseg_keras.evaluate --model "$model" --datasets-from configs/general_data.yaml --out "$out"
done
