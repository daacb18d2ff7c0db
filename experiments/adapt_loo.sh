#!/usr/bin/env bash
# Site adaptation measured as a user meets it: lraspp_general_without_dhcn (the general recipe that never saw
# DHCN's indoor floors) adapted to DHCN with frames chosen by navseg-adapt select, scored on DHCN's val split,
# fp32 and int8 (each adapted model exported as navseg-adapt export does), train + export timed; then the
# default strategy checked on CamVid, with the general model that never saw CamVid.
#   bash experiments/adapt_loo.sh             # tables under runs/adapt_loo_lraspp/ and runs/adapt_camvid/
#   PUBLISH=1 bash experiments/adapt_loo.sh   # also writes docs/reports/adaptation.md's generated tables
# A killed run resumes: a cell whose result was made from the same parent file and recipe is not run again.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
publish() { [ "${PUBLISH:-0}" = 1 ] && echo --publish "docs/reports/adaptation.md#$1"; true; }
L=($PY experiments/adapt_curve.py --parent saved_models/lraspp_general_without_dhcn.keras
   --selector saved_models/lraspp_general_without_dhcn_int8.tflite --domain folder:../shared/datasets/dhcn_indoor
   --ground-ids 1 --void-ids 255 --export --out runs/adapt_loo_lraspp)
# the selection strategies (even, the default) against random draws, ten frames, three seeds each
"${L[@]}" --counts 10 --seeds 0,1,2 --strategies even,random,spread_uncertain,diverse_uncertain,diverse $(publish adapt_dhcn)
# the default with fewer and more frames, the same steps whatever the count
"${L[@]}" --counts 5,10,20,50 --seeds 0,1,2 --strategies even $(publish adapt_dhcn_counts)
# the default with shorter and longer schedules (one seed each)
"${L[@]}" --counts 10 --seeds 0 --strategies even --recipe epochs=8 --recipe epochs=16 $(publish adapt_dhcn_epochs)
# the default (even, chosen on DHCN above) checked on a domain that took no part in choosing it: CamVid, with the
# general model that never saw it
$PY experiments/adapt_curve.py --parent saved_models/navseg_general_without_camvid.keras \
  --selector saved_models/navseg_general_without_camvid_int8.tflite --domain camvid:../shared/datasets/camvid \
  --ground-ids 3,4 --void-ids 11 --export --out runs/adapt_camvid --counts 10 --seeds 0,1,2 \
  --strategies even,random --recipe epochs=8 $(publish adapt_camvid)
