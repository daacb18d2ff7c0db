#!/usr/bin/env bash
# The light peers on experiments/camvid.sh's recipe: Fast-SCNN, LR-ASPP MobileNetV3-Small (and its minimalistic
# variant), TwinLiteNet+ Nano and Small (navseg_keras/model/peers.py, from scratch), and navseg v2
# (navseg_keras/model/navseg_v2.py; configs/camvid512_navseg_v2.yaml is the same recipe), the same data, size, seed, epochs, augmentation and
# optimizer settings as the zoo's ENet and navseg runs (configs/camvid_navseg.yaml with
# model.name swapped); fp32 and int8 exports; CamVid val scores at the labels' resolution; then
# bench/pareto.py over every finished run of the folder.
#   CAMVID=../shared/datasets/camvid SIZE=512x256 EPOCHS=30 bash experiments/peers.sh [MODEL ...]
# (default: every peer and navseg v2). ENet's row in bench/pareto.py is OUT/enet (experiments/camvid.sh).
# Interrupted? Run it again: each training run resumes from its last finished epoch.
set -euo pipefail
cd "$(dirname "$0")/.."
CAMVID=${CAMVID:-../shared/datasets/camvid}
SIZE=${SIZE:-512x256}
EPOCHS=${EPOCHS:-30}
PY=${PY:-.venv/bin/python}
OUT=${OUT:-runs/camvid_$SIZE}
common=(--set "data.dataset=camvid:$CAMVID" --set "data.input_size=$SIZE" --set "train.epochs=$EPOCHS"
        --set train.seed=0)
models=("$@"); [ $# -gt 0 ] || models=(fast_scnn lraspp_mobilenetv3_small lraspp_mobilenetv3_small_minimalistic
                                       twinlitenet_plus_nano twinlitenet_plus_small navseg_v2)
for peer in "${models[@]}"; do
  $PY -m navseg_keras.train --config camvid_navseg "${common[@]}" --set "model.name=$peer" \
      --set "train.run_dir=$OUT/$peer"
  PY=$PY bash experiments/export_and_score.sh "$OUT/$peer" "$CAMVID"
done
$PY bench/pareto.py --runs-dir "$OUT" --threads 2 --out "$OUT/pareto"
