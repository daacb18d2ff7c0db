#!/usr/bin/env bash
# navseg_general, end to end: the CamVid navseg_pruned (saved_models/navseg_pruned: navseg-128 pruned by L1
# and self-distilled on CamVid) fine-tuned on the general mix at 512x256; fp32 and int8 exports calibrated on the three
# datasets' train frames and verified on their val frames; each val split scored at its labels'
# resolution; the candidate staged in runs/zoo (python experiments/ship.py navseg_general ships it and renders
# its card and docs/reports/generalization.md). Every recipe is a config file under configs/.
#   bash experiments/general.sh
# Interrupted? Run it again: every training run resumes after its last finished epoch.
source "$(dirname "$0")/general_env.sh"
$PY -m navseg_keras.train --config configs/general_navseg_pruned.yaml
RUN=runs/general/navseg_general_512x256
export_and_score general_navseg_pruned "$RUN" navseg_general
$PY experiments/stage_general.py --run "$RUN" --evals runs/general/eval --command "bash experiments/general.sh"
