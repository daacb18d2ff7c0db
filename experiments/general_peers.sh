#!/usr/bin/env bash
# The light peers, ENet and navseg v2 on the general mix, navseg_general's schedule (experiments/general.sh):
# trained at 256x128 (configs/general_<peer>.yaml), fine-tuned one epoch at 512x256
# (configs/general_<peer>_512.yaml); fp32 and int8 exports calibrated on the three datasets' train
# frames and verified on their val frames; each val split scored at its labels' resolution; shipped as
# saved_models/<peer>_general* by experiments/ship.py (which renders its card and docs/reports/generalization.md). Peers as
# arguments, in order (default: lraspp navseg_v2 lraspp_minimalistic fast_scnn enet):
#   bash experiments/general_peers.sh lraspp
# Interrupted? Run it again: every training run resumes after its last finished epoch, and a
# finished export or evaluation is not redone.
source "$(dirname "$0")/general_env.sh"
peers=("$@"); [ $# -gt 0 ] || peers=(lraspp navseg_v2 lraspp_minimalistic fast_scnn enet)
for peer in "${peers[@]}"; do
  [ -f "configs/general_$peer.yaml" ] || { echo "error: no configs/general_$peer.yaml (peers: lraspp navseg_v2 lraspp_minimalistic fast_scnn enet)" >&2; exit 2; }
  $PY -m navseg_keras.train --config "configs/general_$peer.yaml"
  $PY -m navseg_keras.train --config "configs/general_${peer}_512.yaml"
  RUN=runs/general/${peer}_general_512x256
  export_and_score "general_${peer}_512" "$RUN" "${peer}_general"
  # stages runs/zoo/${peer}_general* with its zoo entry (experiments/ship.py ships it and renders its card and docs/reports/generalization.md)
  $PY experiments/stage_general.py --run "$RUN" --evals runs/general/eval \
      --command "bash experiments/general_peers.sh $peer" --peer "$peer"
done
