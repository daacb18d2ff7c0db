"""Fails when the README's first command (the quickstart) trained to less than the README's floor.

    python .ci/check_quickstart.py [runs/quickstart]

The floor (README.md, "Quick start") sits under the validation ground IoU the quickstart reaches on its
default seed (seed 0, which trains to the same score on every run on a CPU here), so a change that makes it
learn worse fails CI. Other seeds land lower (experiments/decoder_seeds.py, docs/reports/skip_decoder.md): the
floor holds the default seed, not every seed.
"""

import json
import sys
from pathlib import Path

FLOOR = 0.88

run = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/quickstart")
metrics = json.loads((run / "metrics.json").read_text())
iou = metrics["val"]["ground_iou"]
print(f"quickstart: validation ground IoU {iou:.4f} after {metrics.get('epochs')} epochs (floor {FLOOR})")
sys.exit(0 if iou >= FLOOR else f"quickstart: ground IoU {iou:.4f} is under the README's floor {FLOOR}")
