"""Writes docs/reports/results.md from the CamVid runs of experiments/camvid.sh (no number typed by hand).

    python experiments/camvid_report.py --runs runs/camvid_240x176 --command "..."

Reads each run's metrics.json, eval_*/report.json, tflite/export_report.json, prune_report.json
and profile/profile.json; copies the plots into docs/img/; writes Table 2 and Table 3 with the
paper's published figures beside the measured ones.
"""

import argparse
import json
import shutil
from pathlib import Path

import numpy as np

from navseg_keras.lite.core.outputs import PUBLISH_HELP, docs_target

REPO = Path(__file__).resolve().parents[1]

RUNS = (("enet", "ENet"), ("navseg128", "navseg-128"), ("navseg_pruned", "navseg pruned to 64 (L1, fine-tuned with ENet as teacher)"))
PAPER = {  # Asadi et al. 2019, Tables 2 and 3 (their own 150-image test set, Tesla K40)
    "ENet": {"recall": 0.9890, "precision": 0.8855, "accuracy": 0.9435, "params": 371116, "size_kb": 2225,
             "ms": 44.7},
    "proposed": {"recall": 0.9908, "precision": 0.8384, "accuracy": 0.9231, "params": 227393, "size_kb": 1068,
                 "ms": 36.5},
}


def _load(path):
    return json.loads(Path(path).read_text())


def table2(runs):
    lines = ["| model | file | recall | precision | accuracy | ground IoU | mean IoU |", "|---|---|---|---|---|---|---|"]
    ious = {}
    for key, label in RUNS:
        for tag, name in (("best_keras", "fp32 .keras"), ("best_int8_tflite", "int8 .tflite")):
            report = runs / key / f"eval_{tag}" / "report.json"
            if not report.exists():
                continue
            s = _load(report)["scores"]
            ious[(key, tag)] = s["ground_iou"]
            lines.append(f"| {label} | {name} | {s['recall']:.4f} | {s['precision']:.4f} | {s['accuracy']:.4f} | "
                         f"{s['ground_iou']:.4f} | {s['mean_iou']:.4f} |")
    for label, p in (("ENet (paper, own test set)", PAPER["ENet"]), ("proposed (paper, own test set)", PAPER["proposed"])):
        lines.append(f"| {label} | | {p['recall']:.4f} | {p['precision']:.4f} | {p['accuracy']:.4f} | | |")
    return "\n".join(lines), ious


def table3(runs):
    """Table 3 from profile/profile.json, and on an AMX CPU the int8 rows of profile_no_amx/ as well.

    XNNPACK picks its kernels once per process, so the no-AMX rows come from a second process;
    each row's ratio is to the ENet fp32 row of its own process (AMX does not touch fp32).
    """
    name_of = {}
    for key, label in RUNS:
        for quant in ("fp32", "int8"):
            name_of[str(runs / key / "tflite" / f"best_{quant}.tflite")] = (key, label, quant)
    lines = ["| model | quant | threads | ms p50 | ms p90 | fps | weights | GMACs | file KB | peak RSS MB | "
             "latency / ENet fp32 | size / ENet fp32 |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    ratios = {}
    sources = [("profile", "", None)]
    if (runs / "profile_no_amx" / "profile.json").exists():
        sources.append(("profile_no_amx", ", no AMX", "int8"))
    for folder, suffix, only in sources:
        rows = _load(runs / folder / "profile.json")
        for threads in sorted({r["threads"] for r in rows}):
            base = next(r for r in rows if r["threads"] == threads and name_of.get(r["model"], ("",))[0] == "enet"
                        and name_of[r["model"]][2] == "fp32")
            for r in (r for r in rows if r["threads"] == threads):
                key, label, quant = name_of.get(r["model"], (r["model"], r["model"], r["kind"]))
                if only and quant != only:
                    continue
                lat, size = r["mean_ms"] / base["mean_ms"], r["size_kb"] / base["size_kb"]
                ratios[(key, quant + suffix, threads)] = lat
                lines.append(f"| {label} | {quant}{suffix} | {threads} | {r['p50_ms']:.2f} | {r['p90_ms']:.2f} | "
                             f"{r['fps']:.1f} | {r['params']:,} | {r['macs'] / 1e9:.3f} | {r['size_kb']:.1f} | "
                             f"{r['peak_rss_mb']:.1f} | {lat:.3f} | {size:.3f} |")
    return "\n".join(lines), ratios


def keras_sizes(runs):
    lines = ["| model | parameters (Keras total) | trainable | GMACs | .keras file KB | params / ENet |",
             "|---|---|---|---|---|---|"]
    enet = _load(runs / "enet" / "metrics.json")["complexity"]["total_params"]
    for key, label in RUNS:
        m = _load(runs / key / "metrics.json")
        c = m["complexity"]
        size = (runs / key / "best.keras").stat().st_size / 1024
        lines.append(f"| {label} | {c['total_params']:,} | {c['trainable_params']:,} | {c['macs'] / 1e9:.3f} | "
                     f"{size:.1f} | {c['total_params'] / enet:.3f} |")
    for label, p in (("ENet (paper)", PAPER["ENet"]), ("proposed (paper)", PAPER["proposed"])):
        lines.append(f"| {label} | {p['params']:,} | | | {p['size_kb']} | {p['params'] / PAPER['ENet']['params']:.3f} |")
    return "\n".join(lines)


def prune_section(runs):
    report = _load(runs / "navseg_pruned" / "prune_report.json")
    lines = ["| stage of the run | parameters | GMACs | .keras KB | val ground IoU | val accuracy |", "|---|---|---|---|---|---|"]
    for key, label in (("before", "before pruning"), ("after_pruning", "right after pruning"),
                       ("after_finetune", "after fine-tuning")):
        if key not in report:
            continue
        r = report[key]
        lines.append(f"| {label} | {r['complexity']['total_params']:,} | {r['complexity']['macs'] / 1e9:.3f} | "
                     f"{r['file_kb']} | {r['val']['ground_iou']:.4f} | {r['val']['accuracy']:.4f} |")
    return "\n".join(lines), report


def export_section(runs):
    lines = ["| model | quant | pixel agreement with Keras | ground IoU Keras | ground IoU tflite | XNNPACK nodes | not delegated |",
             "|---|---|---|---|---|---|---|"]
    for key, label in RUNS:
        report = runs / key / "tflite" / "export_report.json"
        if not report.exists():
            continue
        for quant, e in _load(report)["files"].items():
            x = e["xnnpack"]
            lines.append(f"| {label} | {quant} | {e['pixel_agreement']:.5f} | {e['ground_iou_keras']:.4f} | "
                         f"{e['ground_iou_tflite']:.4f} | {x['delegated']}/{x['nodes']} | "
                         f"{', '.join(x['not_delegated_ops']) or 'none'} |")
    return "\n".join(lines)


def plots(runs, img, prefix):
    from navseg_keras.training.plots import plot_training_curves

    img.mkdir(parents=True, exist_ok=True)
    logs = {label: runs / key / "log.csv" for key, label in RUNS if (runs / key / "log.csv").exists()}
    plot_training_curves(logs, img / f"{prefix}_training_curves.png")
    for source, target in ((runs / "navseg_pruned" / "l1_distributions.png", f"{prefix}_l1_distributions.png"),
                           (runs / "profile" / "profile.png", f"{prefix}_profile.png")):
        if source.exists():
            shutil.copy(source, img / target)
    overlays(runs, img, prefix)


def overlays(runs, img, prefix, count=3):
    """Pruned int8 model's predictions on evenly spaced CamVid val frames, errors coloured."""
    import cv2

    from navseg_keras.lite.core.datasets import find_split, read_labels, validate_split
    from navseg_keras.lite.masks.overlay import overlay
    from navseg_keras.lite.runtime import SegmentationRuntime

    config = (runs / "navseg_pruned" / "config.yaml").read_text()
    spec = next(line.split("dataset:")[1].strip() for line in config.splitlines() if "dataset:" in line)
    split = validate_split(find_split(spec, "val"))
    runtime = SegmentationRuntime(runs / "navseg_pruned" / "tflite" / "best_int8.tflite")
    tiles = []
    for i in np.linspace(0, len(split.pairs) - 1, count).round().astype(int):
        image = cv2.cvtColor(cv2.imread(split.pairs[i][0]), cv2.COLOR_BGR2RGB)
        mask = runtime.predict(image).mask
        tiles.append(overlay(image, mask, read_labels(split.pairs[i][1], split)))
    cv2.imwrite(str(img / f"{prefix}_overlays.png"), cv2.cvtColor(np.concatenate(tiles, axis=1), cv2.COLOR_RGB2BGR))


def ablation_section(path):
    """The pruning ablation (experiments/prune_ablation.py's ablation.json) as Markdown, or a line
    saying how to run it."""
    if not path.exists():
        shown = path.relative_to(REPO) if path.is_relative_to(REPO) else path
        return f"Not run at this size yet: `python experiments/prune_ablation.py` writes {shown}."
    report = json.loads(path.read_text())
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
    return "\n".join(lines)


def size_text(size):
    if size == "512x256":
        return ("Input size: 512x256, the paper's (2:1, so CamVid's 480x360 frames are stretched sideways "
                "for the network; its mask is scored back at 480x360)."
                + (" The earlier comparison at 240x176, without the robustness augmentation and with the "
                   "pruning ablation, is [results_240x176.md](results_240x176.md)."
                   if (REPO / "docs" / "reports" / "results_240x176.md").exists() else ""))
    return (f"Input size: CamVid frames are 480x360; the CPU budget of this machine trains at {size} (the "
            "same 4:3 aspect, a quarter of the pixels). `SIZE=512x256 bash experiments/camvid.sh` runs the "
            "paper's size with the same code.")


def augment_text(runs):
    """The training augmentation, read from a run's config.yaml."""
    from navseg_keras.lite.recipe import load_config, to_dict

    augment = to_dict(load_config(runs / "enet" / "config.yaml"))["data"]["augment"]
    if not augment.get("enabled"):
        return "No augmentation."
    return ("Every model trains with the robustness augmentation (navseg_keras.data.augment: scale, flip, "
            "colour, dusk and night, sensor noise, blur, JPEG, camera roll and pitch; docs/reports/robustness.md).")


def extension_text(extended_from, epochs):
    """How a budget reached in two calls was trained (experiments/camvid.sh's EXTENDED_FROM)."""
    if not extended_from:
        return ""
    return (f"The runs were first trained for {extended_from} epochs, then extended to {epochs} by the same "
            "command with the larger EPOCHS: each resumed run stretched its cosine schedule to the new length "
            "(`learning-rate schedule stretched from A to B steps` in its log), a warm restart, so the budget "
            f"is the same for every model but the schedule is not the single {epochs}-epoch cosine of a fresh run.")


def distill_text(runs):
    """How the pruned model was fine-tuned, read from its run's config.yaml."""
    from navseg_keras.lite.recipe import load_config, to_dict

    config = to_dict(load_config(runs / "navseg_pruned" / "config.yaml"))
    prune, distill = config["prune"], config.get("distill") or {}
    text = f"The pruned model is trained as navseg-128 for {prune['epoch']} epochs, pruned, and fine-tuned for the rest"
    if distill.get("teacher"):
        text += (f" on the labels and on the soft masks of `{distill['teacher']}` (navseg_keras.training.distill: "
                 f"weight {distill['alpha']}, temperature {distill['temperature']})")
    return text + "."


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", required=True)
    parser.add_argument("--command", required=True, help="the command that produced the runs")
    parser.add_argument("--out", help="the report (default: docs/reports/results.md under runs/, or docs/ with --publish)")
    parser.add_argument("--publish", action="store_true", help=PUBLISH_HELP)
    parser.add_argument("--img-prefix", default="camvid", help="file name prefix of the plots in docs/img/")
    parser.add_argument("--extended-from", type=int, default=0,
                        help="the epochs the runs had before an extension (experiments/camvid.sh's EXTENDED_FROM)")
    parser.add_argument("--ablation", default=str(REPO / "runs" / "prune_ablation" / "ablation.json"),
                        help="experiments/prune_ablation.py's ablation.json")
    args = parser.parse_args()
    args.out = args.out or docs_target(REPO, "docs/reports/results.md", args.publish)
    runs = Path(args.runs)
    config = (runs / "navseg128" / "config.yaml").read_text()
    size = next(line.split("input_size:")[1].strip() for line in config.splitlines() if "input_size:" in line)
    t2, ious = table2(runs)
    t3, ratios = table3(runs)
    prune_table, prune = prune_section(runs)
    prefix = args.img_prefix
    plots(runs, Path(args.out).parent.parent / "img", prefix)  # docs/img, which the report links as ../img
    enet_iou, pruned_iou = ious.get(("enet", "best_keras")), ious.get(("navseg_pruned", "best_keras"))
    skip_report = runs / "navseg_skip_pruned" / "eval_best_keras" / "report.json"
    skip_iou = _load(skip_report)["scores"]["ground_iou"] if skip_report.exists() else None
    int8_gap = {key: ious[(key, "best_keras")] - ious[(key, "best_int8_tflite")] for key, _ in RUNS
                if (key, "best_int8_tflite") in ious}
    targets = [
        f"- navseg pruned vs ENet, ground IoU: {pruned_iou:.4f} vs {enet_iou:.4f} "
        f"({(pruned_iou - enet_iou) * 100:+.2f} points; target: within 1.0 point)",
        *([f"- navseg skip pruned vs navseg pruned, ground IoU: {skip_iou:.4f} vs {pruned_iou:.4f} "
           f"({(skip_iou - pruned_iou) * 100:+.2f} points; target: at least the paper layout's)"] if skip_iou else []),
        *[f"- {key} int8 vs fp32 ground IoU: {-gap * 100:+.2f} points (target: within 0.5)" for key, gap in int8_gap.items()],
        *[f"- {key} {quant} latency / ENet fp32 at {threads} thread(s): {ratio:.3f}"
          for (key, quant, threads), ratio in sorted(ratios.items()) if key.startswith("navseg")],
    ]
    text = f"""# Results on CamVid

All figures below were printed by one command, run on this project's CPU machine (2 cores):

```
{args.command}
```

It trains each model on CamVid train (367 frames), selects the checkpoint by validation ground
IoU and reports on CamVid val (101 frames; the test split is held out), scored at each label's own
resolution (480x360) whatever the input size. Ground is Road +
Pavement; Unlabelled pixels are void and excluded from the loss and every score. Training: Adam,
cosine schedule, batch 8, seed 0, the same {_load(runs / "enet" / "metrics.json")["epochs"]} epochs for every model (the pruned model's budget
includes its fine-tuning). {augment_text(runs)} {extension_text(args.extended_from, _load(runs / "enet" / "metrics.json")["epochs"])}
{distill_text(runs)} The paper's figures come from its own 150-image construction-site test
set and a Tesla K40: they are quoted beside ours, not comparable number for number.

{size_text(size)}

## Targets

{chr(10).join(targets)}

## Table 2: accuracy on CamVid val

{t2}

## Model size

{keras_sizes(runs)}

## Table 3: speed on LiteRT (XNNPACK, this machine's CPU, batch 1)

{t3}

Latencies are measured interleaved in one process after warm-up; peak RSS is each model alone
in a fresh process. "weights" counts stored values after batch-norm folding. "no AMX" rows come
from a second profile process run with `--no-amx` (on CPUs with Intel AMX only): XNNPACK's int8
AMX kernels are 64 output channels wide, and these networks' high-resolution layers have 4 to 16
(docs/reports/latency.md, "Why int8 needs `--no-amx` here"); their ratio is to that process's ENet fp32.

![latency and size](../img/{prefix}_profile.png)

## Export verification (CamVid val, all 101 frames)

{export_section(runs)}

## Pruning: L1 filter pruning of stage 3 (128 to 64 channels) at epoch {prune['at_epoch']}

{prune_table}

![L1 distributions per stage before pruning](../img/{prefix}_l1_distributions.png)

### Ablation: which filters to remove, and pruning against training the small model

{ablation_section(Path(args.ablation))}

## Training curves

![training curves](../img/{prefix}_training_curves.png)

## Examples (navseg pruned, int8, CamVid val)

Green: ground found; red: ground missed; yellow: predicted ground that is not.

![overlays](../img/{prefix}_overlays.png)
"""
    Path(args.out).write_text(text)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
