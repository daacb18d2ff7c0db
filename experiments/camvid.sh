#!/usr/bin/env bash
# The CamVid comparison of docs/reports/results.md, end to end: ENet, navseg-128 and navseg pruned to 64
# by L1 and fine-tuned with ENet as its distillation teacher, the same data, size, seed and epoch
# budget for each; fp32 and int8 exports calibrated on CamVid train; Table 2 on CamVid val;
# Table 3 on LiteRT; the report. It also trains the pruned model once more with the lighter skip
# decoder (model.decoder=skip, not the paper's) for its model card and docs/reports/skip_decoder.md; the
# report's tables keep to the paper's three.
#   CAMVID=../shared/datasets/camvid SIZE=512x256 EPOCHS=30 PRUNE_AT=10 bash experiments/camvid.sh
# Interrupted? Run it again: every training run resumes from its last finished epoch. A larger
# EPOCHS extends finished runs (set EXTENDED_FROM to the earlier EPOCHS so the report says so).
set -euo pipefail
cd "$(dirname "$0")/.."
CAMVID=${CAMVID:-../shared/datasets/camvid}
SIZE=${SIZE:-512x256}
EPOCHS=${EPOCHS:-30}
PRUNE_AT=${PRUNE_AT:-10}
PY=${PY:-.venv/bin/python}
OUT=${OUT:-runs/camvid_$SIZE}
# The report under runs/docs/ (scratch); PUBLISH=1 writes docs/ itself. Another size:
#   REPORT=reports/results_320x240.md IMG_PREFIX=camvid_320x240 CARDS=0 SIZE=320x240
REPORT=${REPORT:-reports/results.md}
DOCS=runs/docs; [ "${PUBLISH:-0}" = 1 ] && DOCS=docs
IMG_PREFIX=${IMG_PREFIX:-camvid}
CARDS=${CARDS:-1}  # 1: stage the models and their cards in runs/zoo (then: python experiments/ship.py NAME)
EXTENDED_FROM=${EXTENDED_FROM:-}  # the EPOCHS of an earlier call these runs were extended from (for the report)
common=(--set "data.dataset=camvid:$CAMVID" --set "data.input_size=$SIZE" --set "train.epochs=$EPOCHS"
        --set train.seed=0)

# Each run is a config file (configs/camvid512_*.yaml, named by the model cards); the settings
# below only carry this script's CAMVID, SIZE, EPOCHS, PRUNE_AT and OUT, which default to the configs'.
# ENet first: the pruned models learn from it as well as from the labels (navseg_keras.training.distill).
$PY -m navseg_keras.train --config camvid512_enet "${common[@]}" --set "train.run_dir=$OUT/enet"
# the zoo's pruned navseg of docs/reports/results.md's tables (pruned during training, ENet as teacher); the
# shipped navseg_pruned is pruned from the finished navseg-128 instead (experiments/prune_trained.sh)
$PY -m navseg_keras.train --config camvid_navseg_prune "${common[@]}" --set "prune.epoch=$PRUNE_AT" \
    --set "distill.teacher=$OUT/enet/best.keras" --set "train.run_dir=$OUT/navseg_pruned"
$PY -m navseg_keras.train --config camvid512_navseg_skip_pruned "${common[@]}" --set "prune.epoch=$PRUNE_AT" \
    --set "distill.teacher=$OUT/enet/best.keras" --set "train.run_dir=$OUT/navseg_skip_pruned"
# navseg-128 unpruned last: the shipped default is the pruned model.
$PY -m navseg_keras.train --config camvid512_navseg128 "${common[@]}" --set "train.run_dir=$OUT/navseg128"

for run in navseg128 navseg_pruned navseg_skip_pruned enet; do
  PY=$PY bash experiments/export_and_score.sh "$OUT/$run" "$CAMVID"
done
$PY -m navseg_keras.prune analyze --model "$OUT/navseg_pruned/before_prune.keras" --out "$OUT/navseg_pruned"
$PY -m navseg_keras.profile --models "$OUT/enet/tflite/best_fp32.tflite" "$OUT/enet/tflite/best_int8.tflite" \
    "$OUT/navseg128/tflite/best_fp32.tflite" "$OUT/navseg128/tflite/best_int8.tflite" \
    "$OUT/navseg_pruned/tflite/best_fp32.tflite" "$OUT/navseg_pruned/tflite/best_int8.tflite" \
    --thread-counts 1,2 --runs 100 --out "$OUT/profile"
# XNNPACK's int8 AMX kernels are slow on narrow layers; on an AMX CPU profile once more without them
# (another process: XNNPACK picks its kernels once per process).
if $PY -c "from navseg_keras.lite.runtime.amx import has_amx; raise SystemExit(0 if has_amx() else 1)"; then
  $PY -m navseg_keras.profile --no-amx --models "$OUT/enet/tflite/best_fp32.tflite" \
      "$OUT/navseg128/tflite/best_int8.tflite" "$OUT/navseg_pruned/tflite/best_int8.tflite" \
      --thread-counts 1,2 --runs 100 --out "$OUT/profile_no_amx"
fi
command="CAMVID=$CAMVID SIZE=$SIZE EPOCHS=$EPOCHS PRUNE_AT=$PRUNE_AT bash experiments/camvid.sh"
if [ "$REPORT" != reports/results.md ]; then command="REPORT=$REPORT IMG_PREFIX=$IMG_PREFIX CARDS=$CARDS $command"; fi
if [ -n "$EXTENDED_FROM" ]; then command="EXTENDED_FROM=$EXTENDED_FROM $command"; fi
if [ "$OUT" != "runs/camvid_$SIZE" ]; then command="OUT=$OUT $command"; fi  # another run folder is part of it
$PY experiments/camvid_report.py --runs "$OUT" --command "$command" --out "$DOCS/$REPORT" --img-prefix "$IMG_PREFIX" \
    --extended-from "${EXTENDED_FROM:-0}"
if [ "$CARDS" = 1 ]; then $PY experiments/stage_camvid.py --runs "$OUT" --command "$command"; fi
