"""Pruning ablation on CamVid: L1 selection, random selection, and width-64 from scratch.

    python experiments/prune_ablation.py [--camvid ../shared/datasets/camvid] [--size 240x176]
                                   [--epochs 30] [--prune-at 20] [--seeds 0,1,2] [--out runs/prune_ablation]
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

With several seeds every arm runs once per seed (data order, augmentation, initial weights and
the random arm's choice) under ``OUT/seed{N}``, and the summary gives each arm's mean and sample
standard deviation. Each seed also prints how many stream channels the L1 and random plans share
and a digest of every arm's final weights, so two arms that end with equal scores can be told
apart from one model scored twice.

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

import numpy as np

from navseg_keras.lite.cli import (
    add_publish_flag,
    check_publish_target,
    printed_from_kept_data,
    publish_table,
)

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


def render(report):
    """The ablation's table and what it says (ablation.json, as :func:`summarize` writes it), Markdown."""
    seeds = report["seeds"]
    per_seed = report["per_seed"]
    l1 = report["arms"]["L1 pruning + fine-tune"]["ground_iou_mean"]
    spread = "mean and sample standard deviation over the seeds" if len(seeds) > 1 else "one seed"
    lines = [f"Printed by `{report['command'].strip()}` ({report['size']}, {report['epochs']} epochs, pruned after "
             f"{report['prune_at']}, seeds {', '.join(map(str, seeds))}; per seed the pruning arms share the "
             f"pre-pruning run; {spread}; val scored at the input size, as training validates):", "",
             "| arm | parameters | val ground IoU right after pruning | final val ground IoU | per seed | vs L1 | "
             "final accuracy |", "|---|---|---|---|---|---|---|"]
    for name, arm in report["arms"].items():
        after = arm["right_after_pruning_mean"]
        std = "" if arm["ground_iou_std"] is None else f" ± {arm['ground_iou_std']:.4f}"
        finals = " / ".join(f"{per_seed[str(s)][name]['final']['ground_iou']:.4f}" for s in seeds)
        lines.append(f"| {name} | {arm['params']:,} | {'-' if after is None else format(after, '.4f')} | "
                     f"{arm['ground_iou_mean']:.4f}{std} | {finals} | {(arm['ground_iou_mean'] - l1) * 100:+.2f} | "
                     f"{arm['accuracy_mean']:.4f} |")
    notes = []
    if len(seeds) > 1:
        l1_std = report["arms"]["L1 pruning + fine-tune"]["ground_iou_std"]
        told = []
        for name, arm in report["arms"].items():
            if name != "L1 pruning + fine-tune":
                gap, spread = (arm["ground_iou_mean"] - l1) * 100, max(l1_std, arm["ground_iou_std"]) * 100
                told.append(f"{name} {gap:+.2f} ({'beyond' if abs(gap) > spread else 'within'} {spread:.2f})")
        notes.append("Against L1, in points, beside the larger of the two arms' standard deviations: "
                     + "; ".join(told) + ".")
    shared = report.get("l1_random_shared_channels")
    if shared:
        notes.append("The L1 and random plans keep " + ", ".join(
            f"{shared[str(s)]['shared']} of {shared[str(s)]['of']}" for s in seeds)
            + " stage-3 stream channels in common (seed by seed).")
    distinct = all(len({arm["final_model_digest"] for arm in per_seed[str(s)].values()}) == len(per_seed[str(s)])
                   for s in seeds)
    notes.append("Every arm ends with its own weights (the digests of the final models differ in every seed)."
                 if distinct else "Some arms end with the same weights (equal digests in ablation.json).")
    lines += ["", " ".join(notes)]
    return "\n".join(lines) + "\n"


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is trained
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--camvid", default=str(REPO.parent / "shared" / "datasets" / "camvid"))
    parser.add_argument("--size", default="240x176")
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--prune-at", type=int, default=20)
    parser.add_argument("--out", default="runs/prune_ablation")
    parser.add_argument("--seeds", default="0", help="comma-separated seeds; each seed runs every arm")
    parser.add_argument("--teacher", help="a .keras model of the same input size: adds an arm distilled from it")
    add_publish_flag(parser, "docs/reports/pruning.md#prune_ablation")
    args = parser.parse_args()
    check_publish_target(parser, args.publish)  # before the hours of training, not after them
    if not 0 < args.prune_at < args.epochs:
        parser.error(f"--prune-at must be between 1 and --epochs - 1, got {args.prune_at}")
    seeds = [int(x) for x in args.seeds.split(",")]
    out = Path(args.out)
    per_seed, overlap = {}, {}
    for seed in seeds:
        per_seed[seed], overlap[seed] = run_seed(args, seed, out / f"seed{seed}" if len(seeds) > 1 or seed else out)
    summary = summarize("python experiments/prune_ablation.py " + " ".join(sys.argv[1:]), args.size, args.epochs,
                        args.prune_at, per_seed, overlap)
    (out / "ablation.json").write_text(json.dumps(summary, indent=2) + "\n")
    l1 = summary["arms"]["L1 pruning + fine-tune"]["ground_iou_mean"]
    name_width = max(len(name) for name in summary["arms"])
    print(f"val ground IoU over seeds {args.seeds} (mean, sample std), {args.epochs} epochs at {args.size}:")
    for name, arm in summary["arms"].items():
        std = f" +- {arm['ground_iou_std']:.4f}" if arm["ground_iou_std"] is not None else ""
        print(f"{name:<{name_width}} {arm['params']:>7,} params  {arm['ground_iou_mean']:.4f}{std} "
              f"({(arm['ground_iou_mean'] - l1) * 100:+.2f} points vs L1), accuracy {arm['accuracy_mean']:.4f}")
    print(f"wrote {out / 'ablation.json'}")
    if args.publish:
        publish_table(render, summary, args.publish)


def summarize(command, size, epochs, prune_at, per_seed, overlap):
    """ablation.json: every seed's arms, and per arm the mean and sample std over the seeds (what
    render writes as Markdown). overlap: per seed, how many stage-3 stream channels the
    L1 and random plans keep in common."""
    seeds = list(per_seed)
    summary = {"command": command, "size": size, "epochs": epochs, "prune_at": prune_at, "seeds": seeds,
               "per_seed": {str(k): v for k, v in per_seed.items()},
               "l1_random_shared_channels": {str(k): v for k, v in overlap.items()}, "arms": {}}
    for name in per_seed[seeds[0]]:
        finals = np.array([per_seed[s][name]["final"]["ground_iou"] for s in seeds])
        accuracy = np.array([per_seed[s][name]["final"]["accuracy"] for s in seeds])
        after = [per_seed[s][name]["right_after_pruning"] for s in seeds]
        summary["arms"][name] = {
            "ground_iou_mean": float(finals.mean()),
            "ground_iou_std": float(finals.std(ddof=1)) if len(seeds) > 1 else None,
            "right_after_pruning_mean": None if after[0] is None else float(np.mean([a["ground_iou"] for a in after])),
            "accuracy_mean": float(accuracy.mean()), "params": per_seed[seeds[0]][name]["params"]}
    return summary


def weights_digest(path):
    """A short hash of the weight values in a .keras file: two arms whose final models differ have
    different digests (the values, not the HDF5 bytes, which are not reproducible)."""
    import hashlib
    import io
    import zipfile

    import h5py

    digest = hashlib.sha256()
    with zipfile.ZipFile(path) as archive, h5py.File(io.BytesIO(archive.read("model.weights.h5")), "r") as weights:
        names = []
        weights.visititems(lambda name, item: names.append(name) if isinstance(item, h5py.Dataset) else None)
        for name in sorted(names):
            digest.update(name.encode())
            digest.update(np.ascontiguousarray(weights[name][()]).tobytes())
    return digest.hexdigest()[:12]


def run_seed(args, seed, out):
    """Every arm for one seed; returns {arm name: scores, params, the final model's digest} and the
    overlap of the L1 and random plans."""
    common = [f"data.dataset=camvid:{args.camvid}", f"data.input_size={args.size}", f"train.seed={seed}"]
    # Without pruning the schedule spans --prune-at epochs, as in a pruning run's first phase.
    train(out / "base", [*common, f"train.epochs={args.prune_at}", "prune.enabled=false"])
    arms = {}
    pruning_arms = (("L1 pruning + fine-tune", "l1", []), ("random pruning + fine-tune", "random", []),
                    ("L1 pruning + distillation from the model before pruning", "l1_distill", ["distill.teacher=before_prune"]))
    if args.teacher:
        pruning_arms += ((f"L1 pruning + distillation from {Path(args.teacher).parent.name}", "l1_distill_teacher",
                          [f"distill.teacher={args.teacher}"]),)
    plans = {}
    for name, folder, extra in pruning_arms:
        run_dir = out / folder
        branch(out / "base", run_dir)
        method = folder.split("_")[0]
        metrics = train(run_dir, [*common, f"train.epochs={args.epochs}", f"prune.epoch={args.prune_at}",
                                  f"prune.method={method}", *extra])
        report = json.loads((run_dir / "prune_report.json").read_text())
        plans[folder] = set(report["plan"]["stream_keep"]["stage3"])
        arms[name] = {"right_after_pruning": report["after_pruning"]["val"], "final": metrics["val"],
                      "params": metrics["complexity"]["total_params"],
                      "final_model_digest": weights_digest(run_dir / "best.keras")}
    scratch = train(out / "scratch64", [*common, f"train.epochs={args.epochs}", "prune.enabled=false",
                                        "model.width=64"])
    arms["width 64 from scratch"] = {"right_after_pruning": None, "final": scratch["val"],
                                     "params": scratch["complexity"]["total_params"],
                                     "final_model_digest": weights_digest(out / "scratch64" / "best.keras")}
    shared = len(plans["l1"] & plans["random"])
    print(f"seed {seed}: L1 and random keep {shared} of {len(plans['l1'])} stage-3 stream channels in common; "
          "final model digests " + ", ".join(f"{k} {v['final_model_digest']}" for k, v in arms.items()))
    return arms, {"shared": shared, "of": len(plans["l1"])}


if __name__ == "__main__":
    main()
