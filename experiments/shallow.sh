#!/usr/bin/env bash
# navseg pruned to 64 with the shallow encoder and the skip decoder (model.encoder=shallow,
# model.decoder=skip: stage 2's standard blocks moved to stage 3; not the paper's) on
# experiments/camvid.sh's recipe: the same data, size, seed, epochs, pruning epoch and ENet
# teacher (camvid.sh's run of it, or TEACHER=saved_models/enet.keras: the shipped file, which camvid.sh
# trained); fp32 and int8 exports; CamVid val scores at the labels' resolution, beside the zoo's runs in
# the same folder (bench/pareto.py reads them).
#   CAMVID=../shared/datasets/camvid SIZE=512x256 EPOCHS=30 PRUNE_AT=10 bash experiments/shallow.sh
# Interrupted? Run it again: training resumes from its last finished epoch.
set -euo pipefail
cd "$(dirname "$0")/.."
CAMVID=${CAMVID:-../shared/datasets/camvid}
SIZE=${SIZE:-512x256}
EPOCHS=${EPOCHS:-30}
PRUNE_AT=${PRUNE_AT:-10}
PY=${PY:-.venv/bin/python}
OUT=${OUT:-runs/camvid_$SIZE}
TEACHER=${TEACHER:-$OUT/enet/best.keras}
run=navseg_shallow_skip_pruned
$PY -m navseg_keras.train --config camvid_navseg_prune --set "data.dataset=camvid:$CAMVID" \
    --set "data.input_size=$SIZE" --set "train.epochs=$EPOCHS" --set train.seed=0 --set "prune.epoch=$PRUNE_AT" \
    --set model.encoder=shallow --set model.decoder=skip --set "distill.teacher=$TEACHER" \
    --set "train.run_dir=$OUT/$run"
PY=$PY bash experiments/export_and_score.sh "$OUT/$run" "$CAMVID"
