"""Pruning ablation on CamVid: L1 selection, random selection, and width-64 from scratch.

    python bench/prune_ablation.py [--camvid ../shared/datasets/camvid] [--size 240x176]
                                   [--epochs 30] [--prune-at 20] [--out runs/prune_ablation]

Three training runs with the same data, size, seed and epoch budget: navseg-128 pruned by L1 at
``--prune-at`` then fine-tuned; the same with randomly chosen filters; navseg-64 trained from
scratch for all epochs. Prints the validation ground IoU of each and its difference to L1.
Runs resume when repeated.
"""

import argparse
import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def run(config, run_dir, sets):
    command = [sys.executable, "-m", "navseg_keras.train", "--config", config,
               *[a for s in [*sets, f"train.run_dir={run_dir}"] for a in ("--set", s)]]
    subprocess.run(command, cwd=REPO, check=True)
    return json.loads((Path(run_dir) / "metrics.json").read_text())["val"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--camvid", default=str(REPO.parent / "shared" / "datasets" / "camvid"))
    parser.add_argument("--size", default="240x176")
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--prune-at", type=int, default=20)
    parser.add_argument("--out", default="runs/prune_ablation")
    args = parser.parse_args()
    common = [f"data.dataset=camvid:{args.camvid}", f"data.input_size={args.size}", f"train.epochs={args.epochs}",
              "train.seed=0"]
    out = Path(args.out)
    results = {
        "L1 pruning + fine-tune": run("camvid_navseg_prune", out / "l1", [*common, f"prune.epoch={args.prune_at}"]),
        "random pruning + fine-tune": run("camvid_navseg_prune", out / "random",
                                          [*common, f"prune.epoch={args.prune_at}", "prune.method=random"]),
        "width 64 from scratch": run("camvid_navseg", out / "scratch64", [*common, "model.width=64"]),
    }
    l1 = results["L1 pruning + fine-tune"]["ground_iou"]
    for name, scores in results.items():
        print(f"{name:<28} val ground IoU {scores['ground_iou']:.4f} ({(scores['ground_iou'] - l1) * 100:+.2f} "
              f"points vs L1), accuracy {scores['accuracy']:.4f}")


if __name__ == "__main__":
    main()
