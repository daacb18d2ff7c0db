"""Pruning ablation on CamVid: L1 selection, random selection, and width-64 from scratch.

    python experiments/prune_ablation.py [--camvid ../shared/datasets/camvid] [--size 240x176]
                                   [--epochs 30] [--prune-at 20] [--out runs/prune_ablation]
                                   [--teacher runs/camvid_240x176/enet/best.keras]

Same data, size, seed, optimizer settings and epoch budget for every arm:

- base: navseg-128 trained for ``--prune-at`` epochs (shared by the two pruning arms, so they
  differ only in which filters they remove);
- L1: the base pruned by L1 norm, then fine-tuned to ``--epochs``;
- random: the base pruned with randomly chosen filters, then fine-tuned the same way;
- L1 + distillation: as L1, with the base model as the fine-tuning teacher
  (``distill.teacher=before_prune``, navseg_keras.training.distill);
- with ``--teacher M.keras`` (e.g. experiments/camvid.sh's ENet), L1 + distillation from that model;
- scratch: navseg-64 (the pruned layout) trained from scratch for all ``--epochs``.

Each arm is an ordinary ``navseg_keras.train`` run (configs/camvid_navseg_prune.yaml), so the whole
script resumes when repeated. Prints, and writes to ``OUT/ablation.json``, the validation scores
of each arm right after pruning and at the end, with the difference to L1.
"""

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CONFIG = "camvid_navseg_prune"
BRANCH_FILES = ("last.keras", "best.keras", "state.json", "log.csv")  # what a resumed run reads


def train(run_dir, sets):
    command = [sys.executable, "-m", "navseg_keras.train", "--config", CONFIG,
               *[a for s in [*sets, f"train.run_dir={run_dir}"] for a in ("--set", s)]]
    subprocess.run(command, cwd=REPO, check=True)
    return json.loads((Path(run_dir) / "metrics.json").read_text())


def branch(base, run_dir):
    """Starts a pruning arm from the base run's state at the prune epoch (once)."""
    run_dir = Path(run_dir)
    if (run_dir / "state.json").exists():
        return  # already branched (and maybe further along): resume it
    run_dir.mkdir(parents=True, exist_ok=True)
    for name in BRANCH_FILES:
        shutil.copy2(base / name, run_dir / name)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--camvid", default=str(REPO.parent / "shared" / "datasets" / "camvid"))
    parser.add_argument("--size", default="240x176")
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--prune-at", type=int, default=20)
    parser.add_argument("--out", default="runs/prune_ablation")
    parser.add_argument("--teacher", help="a .keras model of the same input size: adds an arm distilled from it")
    args = parser.parse_args()
    if not 0 < args.prune_at < args.epochs:
        parser.error(f"--prune-at must be between 1 and --epochs - 1, got {args.prune_at}")
    out = Path(args.out)
    common = [f"data.dataset=camvid:{args.camvid}", f"data.input_size={args.size}", "train.seed=0"]
    # Without pruning the schedule spans --prune-at epochs, as in a pruning run's first phase.
    train(out / "base", [*common, f"train.epochs={args.prune_at}", "prune.enabled=false"])
    arms = {}
    pruning_arms = (("L1 pruning + fine-tune", "l1", []), ("random pruning + fine-tune", "random", []),
                    ("L1 pruning + distillation from the model before pruning", "l1_distill", ["distill.teacher=before_prune"]))
    if args.teacher:
        pruning_arms += ((f"L1 pruning + distillation from {Path(args.teacher).parent.name}", "l1_distill_teacher",
                          [f"distill.teacher={args.teacher}"]),)
    for name, folder, extra in pruning_arms:
        run_dir = out / folder
        branch(out / "base", run_dir)
        method = folder.split("_")[0]
        metrics = train(run_dir, [*common, f"train.epochs={args.epochs}", f"prune.epoch={args.prune_at}",
                                  f"prune.method={method}", *extra])
        report = json.loads((run_dir / "prune_report.json").read_text())
        arms[name] = {"right_after_pruning": report["after_pruning"]["val"], "final": metrics["val"],
                      "params": metrics["complexity"]["total_params"]}
    scratch = train(out / "scratch64", [*common, f"train.epochs={args.epochs}", "prune.enabled=false",
                                        "model.width=64"])
    arms["width 64 from scratch"] = {"right_after_pruning": None, "final": scratch["val"],
                                     "params": scratch["complexity"]["total_params"]}
    l1 = arms["L1 pruning + fine-tune"]["final"]["ground_iou"]
    summary = {"command": "python experiments/prune_ablation.py " + " ".join(sys.argv[1:]), "size": args.size,
               "epochs": args.epochs, "prune_at": args.prune_at, "seed": 0, "arms": arms}
    (out / "ablation.json").write_text(json.dumps(summary, indent=2) + "\n")
    name_width = max(len(name) for name in arms)
    for name, arm in arms.items():
        iou = arm["final"]["ground_iou"]
        after = arm["right_after_pruning"]
        after_text = f"right after pruning {after['ground_iou']:.4f}, " if after else ""
        print(f"{name:<{name_width}} {arm['params']:>7,} params  {after_text}val ground IoU {iou:.4f} "
              f"({(iou - l1) * 100:+.2f} points vs L1), accuracy {arm['final']['accuracy']:.4f}")
    print(f"wrote {out / 'ablation.json'}")


if __name__ == "__main__":
    main()
