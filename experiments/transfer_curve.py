"""The paper's transfer-learning claim, measured: val ground IoU against the number of labelled frames.

    python experiments/transfer_curve.py [--camvid ../shared/datasets/camvid] [--size 240x176]
        [--counts 10,25,50,100,0] [--seeds 0,1] [--steps 600] [--epochs 10] [--source-epochs 30]
        [--reverse] [--out runs/transfer] [--report docs/reports/transfer.md] [--publish]
    python experiments/transfer_curve.py --render-from docs/reports/data/transfer.json --report FILE

Arms, each an ordinary ``navseg_keras.train`` run (so the script resumes when repeated):

- source: navseg-128 trained on the built-in synthetic construction-site scenes
  (``--source-epochs`` epochs, seed 0);
- for each labelled-frame count N (``data.train_limit``; 0 = every frame) and seed: navseg-128
  on CamVid from scratch, and the same from the synthetic source (``train.init_from``);
- with ``--reverse``, the other direction: synthetic targets with N labels, from scratch and
  from a model trained on all of CamVid at the same size (the "all" scratch run of seed 0).

Every target run has the same budget whatever N: ``--epochs`` epochs of ``--steps / --epochs``
batches (``train.steps_per_epoch``), so a run with 10 frames sees them as often as it needs to
take as many optimizer steps as a run with all 367. The subsets are nested per seed (the 10 frames
are among the 25). Writes ``OUT/transfer.json``, the plot and the Markdown report; with
``--publish`` the report's data is kept beside it (docs/reports/data/transfer.json), from which
``--render-from`` writes the same report again, training nothing.
"""

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from navseg_keras.lite.core.outputs import PUBLISH_HELP, docs_target, write_report_data

REPO = Path(__file__).resolve().parents[1]


def train(run_dir, sets):
    command = [sys.executable, "-m", "navseg_keras.train",
               *[a for s in [*sets, f"train.run_dir={run_dir}", "train.tensorboard=false"] for a in ("--set", s)]]
    subprocess.run(command, cwd=REPO, check=True)
    return json.loads((Path(run_dir) / "metrics.json").read_text())


def label(count):
    return "all" if count == 0 else str(count)


def curves(args, out, target, source, seeds, counts):
    """{arm: {count: [ground IoU per seed]}} for scratch and from ``source`` on ``target``."""
    steps_per_epoch = max(1, args.steps // args.epochs)
    common = [*target, f"data.input_size={args.size}", f"train.epochs={args.epochs}",
              f"train.steps_per_epoch={steps_per_epoch}"]
    results = {"from scratch": {}, "from the source model": {}}
    for count in counts:
        for seed in seeds:
            sets = [*common, f"data.train_limit={count}", f"train.seed={seed}"]
            for arm, folder, extra in (("from scratch", "scratch", []),
                                       ("from the source model", "transfer", [f"train.init_from={source}"])):
                metrics = train(out / f"{folder}_n{label(count)}_seed{seed}", [*sets, *extra])
                results[arm].setdefault(label(count), []).append(metrics["val"]["ground_iou"])
    return results


def table(results):
    counts = list(next(iter(results.values())))
    lines = ["| labelled frames | " + " | ".join(results) + " | transfer - scratch |",
             "|---|" + "---|" * (len(results) + 1)]
    for count in counts:
        cells = [f"{np.mean(results[arm][count]):.4f} ± {np.std(results[arm][count]):.4f}" for arm in results]
        gain = np.mean(results["from the source model"][count]) - np.mean(results["from scratch"][count])
        lines.append(f"| {count} | " + " | ".join(cells) + f" | {gain * 100:+.2f} points |")
    return "\n".join(lines)


def plot(panels, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.6), squeeze=False)
    for ax, (title, results) in zip(axes[0], panels.items(), strict=True):
        counts = list(next(iter(results.values())))
        x = np.arange(len(counts))
        for arm, values in results.items():
            means = [np.mean(values[c]) for c in counts]
            spread = [np.std(values[c]) for c in counts]
            ax.errorbar(x, means, yerr=spread, marker="o", capsize=3, label=arm)
        ax.set(xticks=x, xticklabels=counts, xlabel="labelled training frames", ylabel="val ground IoU", title=title)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def render(data):
    """The report from a run's transfer.json: every figure from it."""
    sections = "\n\n".join(f"### {title}\n\n{table(results)}" for title, results in data["panels"].items())
    return REPORT.format(command=data["command"], size=data["size"], steps=data["steps"], epochs=data["epochs"],
                         seeds=", ".join(map(str, data["seeds"])), source_epochs=data["source_epochs"],
                         sections=sections)


def main():
    if "--render-from" in sys.argv:  # the report from kept data: no training, no TensorFlow
        parser = argparse.ArgumentParser(description="write the report of a run's transfer.json")
        parser.add_argument("--render-from", required=True, metavar="JSON")
        parser.add_argument("--report", required=True, help="the page to write")
        args = parser.parse_args()
        Path(args.report).write_text(render(json.loads(Path(args.render_from).read_text())))
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--camvid", default=str(REPO.parent / "shared" / "datasets" / "camvid"))
    parser.add_argument("--size", default="240x176")
    parser.add_argument("--counts", default="10,25,50,100,0", help="labelled frames per run; 0 = all")
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument("--steps", type=int, default=600, help="optimizer steps per target run")
    parser.add_argument("--epochs", type=int, default=10, help="validations per target run")
    parser.add_argument("--source-epochs", type=int, default=30)
    parser.add_argument("--reverse", action="store_true", help="also CamVid -> synthetic")
    parser.add_argument("--out", default="runs/transfer")
    parser.add_argument("--report", help="default: docs/reports/transfer.md under runs/, or docs/ with --publish")
    parser.add_argument("--publish", action="store_true", help=PUBLISH_HELP)
    args = parser.parse_args()
    args.report = args.report or docs_target(Path(__file__).resolve().parents[1], "docs/reports/transfer.md",
                                             args.publish)
    counts = [int(c) for c in args.counts.split(",")]
    seeds = [int(s) for s in args.seeds.split(",")]
    if args.steps < args.epochs:
        parser.error(f"--steps ({args.steps}) must be at least --epochs ({args.epochs})")
    out = Path(args.out)
    source = out / "source_synthetic"
    train(source, [f"data.input_size={args.size}", f"train.epochs={args.source_epochs}", "train.seed=0"])
    camvid = [f"data.dataset=camvid:{args.camvid}"]
    panels = {"CamVid target, synthetic source": curves(args, out, camvid, source / "best.keras", seeds, counts)}
    if args.reverse:
        camvid_all = out / "scratch_nall_seed0" / "best.keras"
        if not camvid_all.exists():
            parser.error("--reverse needs the all-frames CamVid run: include 0 in --counts and seed 0 in --seeds")
        panels["synthetic target, CamVid source"] = curves(args, out / "reverse", [], camvid_all, seeds,
                                                           [c for c in counts if c])
    command = "python experiments/transfer_curve.py " + " ".join(sys.argv[1:])
    data = {"command": command, "size": args.size, "steps": args.steps, "epochs": args.epochs, "seeds": seeds,
            "source_epochs": args.source_epochs, "panels": panels}
    (out / "transfer.json").write_text(json.dumps(data, indent=1))
    image = Path(args.report).parent.parent / "img" / "transfer_curve.png"  # docs/img, which the report links
    image.parent.mkdir(parents=True, exist_ok=True)
    plot(panels, image)
    for title, results in panels.items():
        print(title)
        print(table(results))
    Path(args.report).parent.mkdir(parents=True, exist_ok=True)
    Path(args.report).write_text(render(data))
    if args.publish:
        write_report_data(args.report, data)
    print(f"wrote {args.report} and {image}")


REPORT = """# Transfer learning with few labels

The paper's first contribution is transfer learning for sites with few labelled frames. This page
measures it: navseg-128 trained on N labelled CamVid frames, from scratch and initialised from a
model trained on the built-in synthetic construction-site scenes (`train.init_from`), with the
same budget for every run ({steps} optimizer steps over {epochs} epochs at {size}; the source
trained {source_epochs} epochs on 320 scenes). Every run uses configs/quickstart.yaml's settings
(Adam at 0.005 with a cosine schedule, batch 8, the paper's augmentation) with only the data, size,
budget and initialisation changed. Val ground IoU on all 101 CamVid val frames, at the model
size, mean ± standard deviation over seeds {seeds} (the seed picks the frames, the initial
weights, the order and the augmentation).

Command: `{command}`

{sections}

![val ground IoU against labelled frames](../img/transfer_curve.png)
"""


if __name__ == "__main__":
    main()
