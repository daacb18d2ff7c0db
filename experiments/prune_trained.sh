#!/usr/bin/env bash
# navseg pruned from a finished navseg-128, in the paper's order (train, prune, fine-tune), and
# distilled from that same model during fine-tuning, then exported and scored: the recipe of the
# shipped navseg_pruned (its card), the most robust of the pruning recipes tried. camvid.sh's pruned model prunes after
# 10 of 30 epochs and learns from ENet instead.
#   CAMVID=../shared/datasets/camvid FROM=saved_models/navseg128.keras EPOCHS=20 bash experiments/prune_trained.sh
# TEACHER=before_prune (default: the model as it was before pruning) or a .keras file;
# TEACHER_SEES=augmented (default: the student's frame, the shipped recipe) or clean (the frame
# before the photometric augmentation). Further arguments go to the training command (e.g.
# --set data.augment.dark_probability=0.4, with RUN=another folder). Interrupted? Run it again:
# training resumes from its last finished epoch.
set -euo pipefail
cd "$(dirname "$0")/.."
CAMVID=${CAMVID:-../shared/datasets/camvid}
FROM=${FROM:-saved_models/navseg128.keras}
SIZE=${SIZE:-512x256}
EPOCHS=${EPOCHS:-20}
TEACHER=${TEACHER:-before_prune}
TEACHER_SEES=${TEACHER_SEES:-augmented}
PY=${PY:-.venv/bin/python}
RUN=${RUN:-runs/camvid_$SIZE/navseg_pruned_from_trained_$TEACHER_SEES}
# configs/camvid512_navseg_pruned.yaml is the shipped recipe; the settings carry this script's variables
$PY -m navseg_keras.train --config camvid512_navseg_pruned --set "data.dataset=camvid:$CAMVID" \
    --set "data.input_size=$SIZE" --set "train.epochs=$EPOCHS" \
    --set "train.init_from=$FROM" --set "distill.teacher=$TEACHER" \
    --set "distill.teacher_sees=$TEACHER_SEES" --set "train.run_dir=$RUN" "$@"
PY=$PY bash experiments/export_and_score.sh "$RUN" "$CAMVID"
