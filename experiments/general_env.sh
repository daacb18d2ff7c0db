# Sourced by the general-mix scripts (general.sh, general_loo.sh, general_peers.sh, general_robustness.sh):
# strict mode, the repository root, the interpreter, and the one export-and-score step they share.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
CAMVID=${CAMVID:-../shared/datasets/camvid}

# export_and_score CONFIG RUN PREFIX: RUN's best.keras exported as CONFIG's export: section says (int8
# calibrated on the recipe's own datasets), unless RUN/tflite holds it; then its .keras and int8 files
# scored on the general mix's val splits into runs/general/eval/PREFIX_<file>, unless done.
export_and_score() {
  local config=$1 run=$2 prefix=$3 model out
  [ -f "$run/tflite/best_int8.tflite" ] || $PY -m navseg_keras.export --config "$config" --model "$run/best.keras" --out "$run/tflite"
  for model in "$run/best.keras" "$run/tflite/best_int8.tflite"; do
    out=runs/general/eval/${prefix}_$(basename "$model" | tr . _)
    [ -f "$out/report.json" ] || $PY -m navseg_keras.evaluate --model "$model" --config general_data --out "$out"
  done
}
