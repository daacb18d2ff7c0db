#!/usr/bin/env bash
# Site adaptation measured as a user meets it: navseg_general_without_dhcn (the general recipe that never saw
# DHCN's indoor floors) adapted to DHCN with frames chosen by navseg-adapt select, scored on DHCN's val split,
# fp32 and int8 (each adapted model exported as navseg-adapt export does), train + export timed.
#   bash experiments/adapt_loo.sh            # writes runs/adapt_loo/curve.md; docs/reports/adaptation.md quotes it
# Cells in order of value; a killed run resumes (finished cells are skipped).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
A=($PY experiments/adapt_curve.py --parent saved_models/navseg_general_without_dhcn.keras
   --selector saved_models/navseg_general_without_dhcn_int8.tflite --domain folder:../shared/datasets/dhcn_indoor
   --ground-ids 1 --void-ids 255 --export --out runs/adapt_loo)
# the shipped recipe (batch 4): selection against random draws, three seeds each
"${A[@]}" --counts 10 --seeds 0,1,2 --strategies diverse_uncertain,random
# the first recipe (batch 8), and one frozen encoder front (faster steps, lower IoU): kept as measured
"${A[@]}" --counts 10 --seeds 0 --strategies diverse_uncertain,random,diverse --recipe batch_size=8
"${A[@]}" --counts 10 --seeds 1 --strategies diverse_uncertain --recipe batch_size=8
"${A[@]}" --counts 10 --seeds 0 --strategies random --recipe freeze=initial+stage2
# longer schedules, timed alone on a 2-core AMD EPYC (docs/reports/adaptation.md, "On an AMD EPYC")
"${A[@]}" --counts 10 --seeds 0 --strategies diverse_uncertain --recipe epochs=16
"${A[@]}" --counts 10 --seeds 0 --strategies diverse_uncertain --recipe epochs=12,learning_rate=0.001
# still to run
"${A[@]}" --counts 10 --seeds 0,1,2 --strategies diverse
"${A[@]}" --counts 5,20,50 --seeds 0,1,2 --strategies diverse_uncertain
