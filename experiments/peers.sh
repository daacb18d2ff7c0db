#!/usr/bin/env bash
# The light peers on experiments/camvid.sh's recipe: Fast-SCNN, LR-ASPP MobileNetV3-Small and TwinLiteNet+ Nano and Small
# (navseg_keras/model/peers.py, from scratch), the same data, size, seed, epochs, augmentation and
# optimizer settings as the zoo's ENet and navseg runs (configs/camvid_navseg.yaml with
# model.name swapped); fp32 and int8 exports; CamVid val scores at the labels' resolution; then
# bench/pareto.py over every finished run of the folder.
#   CAMVID=../shared/datasets/camvid SIZE=512x256 EPOCHS=30 bash experiments/peers.sh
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
for peer in fast_scnn lraspp_mobilenetv3_small twinlitenet_plus_nano twinlitenet_plus_small; do
  $PY -m navseg_keras.train --config camvid_navseg "${common[@]}" --set "model.name=$peer" \
      --set "train.run_dir=$OUT/$peer"
  PY=$PY bash experiments/export_and_score.sh "$OUT/$peer" "$CAMVID"
done
$PY bench/pareto.py --runs "$OUT" --threads 2 --out "$OUT/pareto"
