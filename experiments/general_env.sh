# Sourced by the general-mix scripts (general.sh, general_loo.sh, general_peers.sh): strict mode, the
# repository root, and the interpreter and dataset paths each of them takes from the environment.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
CAMVID=${CAMVID:-../shared/datasets/camvid}
LUMS=${LUMS:-../shared/datasets/lums_campus}
DHCN=${DHCN:-../shared/datasets/dhcn_indoor}
