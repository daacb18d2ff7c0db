#!/usr/bin/env bash
# Site adaptation measured as a user meets it: lraspp_general_without_dhcn and navseg_general_without_dhcn (the
# general recipes that never saw DHCN's indoor floors) adapted to DHCN with frames chosen by navseg-adapt select, scored on DHCN's val split,
# fp32 and int8 (each adapted model exported as navseg-adapt export does), train + export timed.
#   bash experiments/adapt_loo.sh            # writes runs/adapt_loo/curve.md; docs/reports/adaptation.md quotes it
# Cells in order of value; a killed run resumes (finished cells are skipped).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
A=($PY experiments/adapt_curve.py --parent saved_models/navseg_general_without_dhcn.keras
   --selector saved_models/navseg_general_without_dhcn_int8.tflite --domain folder:../shared/datasets/dhcn_indoor
   --ground-ids 1 --void-ids 255 --export --out runs/adapt_loo)
# LR-ASPP's general recipe without DHCN (MODEL=lraspp bash experiments/general_loo.sh dhcn) on the shipped
# recipe (24 epochs): the selection strategies (even, the default; spread_uncertain; diverse_uncertain; diverse)
# against random draws, three seeds each; then 8 and 16 epochs; then the curve of 5, 20 and 50 frames
L=($PY experiments/adapt_curve.py --parent saved_models/lraspp_general_without_dhcn.keras
   --selector saved_models/lraspp_general_without_dhcn_int8.tflite --domain folder:../shared/datasets/dhcn_indoor
   --ground-ids 1 --void-ids 255 --export --out runs/adapt_loo_lraspp)
"${L[@]}" --counts 10 --seeds 0,1,2 --strategies spread_uncertain,diverse_uncertain,diverse,random,even
"${L[@]}" --counts 10 --seeds 0 --strategies diverse_uncertain --recipe epochs=8
"${L[@]}" --counts 10 --seeds 0 --strategies diverse_uncertain --recipe epochs=16
"${L[@]}" --counts 5,20,50 --seeds 0,1,2 --strategies spread_uncertain
# navseg_general's recipe without DHCN: the recipe of 8 epochs (batch 4), selection against random draws,
# three seeds each. The A cells of docs/reports/adaptation.md were measured on the earlier, from-scratch
# navseg_general_without_dhcn (git show dcfe8ab:saved_models/navseg_general_without_dhcn.keras); rerun
# (with --out elsewhere), they measure the shipped one
"${A[@]}" --counts 10 --seeds 0,1,2 --strategies diverse_uncertain,random --recipe epochs=8
# the first recipe (batch 8), and one frozen encoder front (faster steps, lower IoU): kept as measured
"${A[@]}" --counts 10 --seeds 0 --strategies diverse_uncertain,random,diverse --recipe epochs=8,batch_size=8
"${A[@]}" --counts 10 --seeds 1 --strategies diverse_uncertain --recipe epochs=8,batch_size=8
"${A[@]}" --counts 10 --seeds 0 --strategies random --recipe epochs=8,freeze=initial+stage2
# longer schedules, timed alone on a 2-core AMD EPYC (docs/reports/adaptation.md, "On an AMD EPYC")
"${A[@]}" --counts 10 --seeds 0 --strategies diverse_uncertain --recipe epochs=16
"${A[@]}" --counts 10 --seeds 0 --strategies diverse_uncertain --recipe epochs=12,learning_rate=0.001
# still to run
"${A[@]}" --counts 10 --seeds 0,1,2 --strategies diverse --recipe epochs=8
# the default (even, chosen on DHCN above) checked on a domain that took no part in choosing it: CamVid, with the
# general model that never saw it (docs/reports/adaptation.md, last section; --publish writes its table)
$PY experiments/adapt_curve.py --parent saved_models/navseg_general_without_camvid.keras \
  --selector saved_models/navseg_general_without_camvid_int8.tflite --domain camvid:../shared/datasets/camvid \
  --ground-ids 3,4 --void-ids 11 --export --out runs/adapt_camvid --counts 10 --seeds 0,1,2 \
  --strategies even,random --recipe epochs=8 ${PUBLISH:+--publish docs/reports/adaptation.md#adapt_camvid}
