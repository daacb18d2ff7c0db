#!/usr/bin/env bash
# navseg pruned to 64 with the shallow encoder and the skip decoder (model.encoder=shallow,
# model.decoder=skip: stage 2's standard blocks moved to stage 3; not the paper's) on
# experiments/camvid.sh's recipe: the same data, size, seed, epochs, pruning epoch and ENet teacher
# (camvid.sh's run of it, or TEACHER=saved_models/enet.keras: the shipped file, which camvid.sh
# trained), beside the paper's layout on that recipe (camvid.sh's navseg_pruned command: a run camvid.sh
# already finished is reused); fp32 and int8 exports; CamVid val scores at the labels' resolution, in
# camvid.sh's run folder; then docs/reports/shallow_encoder.md's accuracy table (under runs/docs/ unless
# PUBLISH=1), which sets them beside the shipped ENet and navseg_skip_pruned (camvid.sh's too).
#   TEACHER=saved_models/enet.keras CAMVID=../shared/datasets/camvid SIZE=512x256 EPOCHS=30 PRUNE_AT=10 bash experiments/shallow.sh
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
common=(--config camvid_navseg_prune --set "data.dataset=camvid:$CAMVID" --set "data.input_size=$SIZE"
        --set "train.epochs=$EPOCHS" --set train.seed=0 --set "prune.epoch=$PRUNE_AT" --set "distill.teacher=$TEACHER")
for run in navseg_pruned navseg_shallow_skip_pruned; do
  layout=(); [ "$run" = navseg_shallow_skip_pruned ] && layout=(--set model.encoder=shallow --set model.decoder=skip)
  # a finished run is reused, one with another config refused (navseg_keras.training.run_dir)
  $PY -m navseg_keras.train "${common[@]}" "${layout[@]}" --set "train.run_dir=$OUT/$run"
  PY=$PY bash experiments/export_and_score.sh "$OUT/$run" "$CAMVID"
done
page=runs/docs/reports/shallow_encoder.md
if [ "${PUBLISH:-0}" = 1 ]; then page=docs/reports/shallow_encoder.md
else mkdir -p "$(dirname "$page")" && cp docs/reports/shallow_encoder.md "$page"; fi
# timed: run it with nothing else busy
$PY experiments/decoder_compare.py --models saved_models/enet.keras "$OUT/navseg_pruned/best.keras" \
    saved_models/navseg_skip_pruned.keras "$OUT/navseg_shallow_skip_pruned/best.keras" --data "camvid:$CAMVID" \
    --publish "$page#shallow_accuracy"
