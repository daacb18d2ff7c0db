"""Writes docs/reports/results.md from the CamVid runs of experiments/camvid.sh, and keeps what it read as data
beside the page (docs/reports/data/results.json), so the page can be rendered again with no run at hand.

    python experiments/camvid_report.py --runs runs/camvid_512x256 --command "..."           # runs/docs/reports/
    python experiments/camvid_report.py --runs runs/camvid_512x256 --command "..." --publish # docs/reports/
    python experiments/camvid_report.py --render-from docs/reports/data/results.json --out docs/reports/results.md

Reads each run's metrics.json, eval_*/report.json, tflite/export_report.json, prune_report.json,
and profile/profile.json; copies the plots into docs/img/;
writes Table 2 and Table 3 with the paper's published figures beside the measured ones.
"""

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from navseg_keras.lite.core.outputs import PUBLISH_HELP, docs_target, publish_report

REPO = Path(__file__).resolve().parents[1]

RUNS = (("enet", "ENet"), ("navseg128", "navseg-128"), ("navseg_pruned", "navseg pruned to 64 (L1, fine-tuned with ENet as teacher)"))
LABEL = dict(RUNS)
EVALUATIONS = (("best_keras", "fp32 .keras"), ("best_int8_tflite", "int8 .tflite"))
PAPER = {  # Asadi et al. 2019, Tables 2 and 3 (their own 150-image test set, Tesla K40)
    "ENet": {"recall": 0.9890, "precision": 0.8855, "accuracy": 0.9435, "params": 371116, "size_kb": 2225,
             "ms": 44.7},
    "proposed": {"recall": 0.9908, "precision": 0.8384, "accuracy": 0.9231, "params": 227393, "size_kb": 1068,
                 "ms": 36.5},
}
PROFILE_FIELDS = ("threads", "params", "macs", "size_kb", "mean_ms", "p50_ms", "p90_ms", "fps", "peak_rss_mb")


def _load(path):
    return json.loads(Path(path).read_text())


# ---- reading the runs: every figure the page shows, as data -------------------------------------------------

def evaluations(runs):
    """Each run's scores on CamVid val, ``{run: {evaluation: scores}}`` (the skip-decoder run's too)."""
    found = {}
    for key in (*LABEL, "navseg_skip_pruned"):
        for tag, _ in EVALUATIONS:
            report = runs / key / f"eval_{tag}" / "report.json"
            if report.exists():
                found.setdefault(key, {})[tag] = _load(report)["scores"]
    return found


def profiles(runs):
    """profile/profile.json (and profile_no_amx/ on an AMX CPU) with each file named by its run and quant."""
    name_of = {str(runs / key / "tflite" / f"best_{quant}.tflite"): (key, quant) for key in LABEL
               for quant in ("fp32", "int8")}
    found = {}
    for folder in ("profile", "profile_no_amx"):
        if (runs / folder / "profile.json").exists():
            found[folder] = [{"run": name_of[r["model"]][0], "quant": name_of[r["model"]][1],
                              **{k: r[k] for k in PROFILE_FIELDS}} for r in _load(runs / folder / "profile.json")]
    return found


def keras_complexity(runs):
    found = {}
    for key in LABEL:
        c = _load(runs / key / "metrics.json")["complexity"]
        found[key] = {"total_params": c["total_params"], "trainable_params": c["trainable_params"], "macs": c["macs"],
                      "keras_kb": round((runs / key / "best.keras").stat().st_size / 1024, 1)}
    return found


def exports(runs):
    found = {}
    for key in LABEL:
        report = runs / key / "tflite" / "export_report.json"
        if report.exists():
            found[key] = {quant: {"pixel_agreement": e["pixel_agreement"], "ground_iou_keras": e["ground_iou_keras"],
                                  "ground_iou_tflite": e["ground_iou_tflite"],
                                  "delegated": e["xnnpack"]["delegated"], "nodes": e["xnnpack"]["nodes"],
                                  "not_delegated_ops": e["xnnpack"]["not_delegated_ops"]}
                          for quant, e in _load(report)["files"].items()}
    return found


def pruning(runs):
    report = _load(runs / "navseg_pruned" / "prune_report.json")
    stages = {key: {"total_params": r["complexity"]["total_params"], "macs": r["complexity"]["macs"],
                    "file_kb": r["file_kb"], "ground_iou": r["val"]["ground_iou"], "accuracy": r["val"]["accuracy"]}
              for key, r in report.items() if key in ("before", "after_pruning", "after_finetune")}
    return {"at_epoch": report["at_epoch"], "stages": stages}


def recipe(runs):
    """What the page says of the training, read from the runs' config.yaml."""
    from navseg_keras.lite.recipe import load_config, to_dict

    enet = to_dict(load_config(runs / "enet" / "config.yaml"))
    pruned = to_dict(load_config(runs / "navseg_pruned" / "config.yaml"))
    distill = pruned.get("distill") or {}
    return {"size": enet["data"]["input_size"], "epochs": _load(runs / "enet" / "metrics.json")["epochs"],
            "augment": bool(enet["data"]["augment"].get("enabled")), "prune_epoch": pruned["prune"]["epoch"],
            "teacher": distill.get("teacher"), "alpha": distill.get("alpha"), "temperature": distill.get("temperature")}


def model_files(runs):
    """The SHA-256 of every model file the figures came from (core/provenance), so a reader can tell them apart."""
    from navseg_keras.lite.core.provenance import sha256

    return {str(path.relative_to(runs)): sha256(path) for key in (*LABEL, "navseg_skip_pruned")
            for path in sorted([runs / key / "best.keras", *(runs / key / "tflite").glob("best_*.tflite")])
            if path.exists()}


def collect(runs, command, extended_from, img_prefix):
    from navseg_keras.lite.core.machine import machine_line

    # camvid.sh writes the report right after Table 3's profile, so this is the machine that timed it
    return {"command": command, "machine": machine_line(), "date": time.strftime("%Y-%m-%d"),
            "extended_from": extended_from, "img_prefix": img_prefix, "recipe": recipe(runs),
            "evaluations": evaluations(runs), "complexity": keras_complexity(runs), "profiles": profiles(runs),
            "exports": exports(runs), "pruning": pruning(runs), "files": model_files(runs)}


# ---- the page, from that data --------------------------------------------------------------------------------

def table2(evaluated):
    lines = ["| model | file | recall | precision | accuracy | ground IoU | mean IoU |", "|---|---|---|---|---|---|---|"]
    for key, label in RUNS:
        for tag, name in EVALUATIONS:
            if tag in evaluated.get(key, {}):
                s = evaluated[key][tag]
                lines.append(f"| {label} | {name} | {s['recall']:.4f} | {s['precision']:.4f} | {s['accuracy']:.4f} | "
                             f"{s['ground_iou']:.4f} | {s['mean_iou']:.4f} |")
    for label, p in (("ENet (paper, own test set)", PAPER["ENet"]), ("proposed (paper, own test set)", PAPER["proposed"])):
        lines.append(f"| {label} | | {p['recall']:.4f} | {p['precision']:.4f} | {p['accuracy']:.4f} | | |")
    return "\n".join(lines)


def table3(profiled):
    """Table 3 from the profile, and on an AMX CPU the int8 rows of the no-AMX profile as well.

    XNNPACK picks its kernels once per process, so the no-AMX rows come from a second process;
    each row's ratio is to the ENet fp32 row of its own process (AMX does not touch fp32).
    """
    lines = ["| model | quant | threads | ms p50 | ms p90 | fps | weights | GMACs | file KB | peak RSS MB | "
             "latency / ENet fp32 | size / ENet fp32 |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    ratios = {}
    for folder, suffix, only in (("profile", "", None), ("profile_no_amx", ", no AMX", "int8")):
        rows = profiled.get(folder, [])
        for threads in sorted({r["threads"] for r in rows}):
            base = next(r for r in rows if r["threads"] == threads and r["run"] == "enet" and r["quant"] == "fp32")
            for r in (r for r in rows if r["threads"] == threads and (not only or r["quant"] == only)):
                lat, size = r["mean_ms"] / base["mean_ms"], r["size_kb"] / base["size_kb"]
                ratios[(r["run"], r["quant"] + suffix, threads)] = lat
                lines.append(f"| {LABEL[r['run']]} | {r['quant']}{suffix} | {threads} | {r['p50_ms']:.2f} | "
                             f"{r['p90_ms']:.2f} | {r['fps']:.1f} | {r['params']:,} | {r['macs'] / 1e9:.3f} | "
                             f"{r['size_kb']:.1f} | {r['peak_rss_mb']:.1f} | {lat:.3f} | {size:.3f} |")
    return "\n".join(lines), ratios


def keras_sizes(complexity):
    lines = ["| model | parameters (Keras total) | trainable | GMACs | .keras file KB | params / ENet |",
             "|---|---|---|---|---|---|"]
    enet = complexity["enet"]["total_params"]
    for key, label in RUNS:
        c = complexity[key]
        lines.append(f"| {label} | {c['total_params']:,} | {c['trainable_params']:,} | {c['macs'] / 1e9:.3f} | "
                     f"{c['keras_kb']:.1f} | {c['total_params'] / enet:.3f} |")
    for label, p in (("ENet (paper)", PAPER["ENet"]), ("proposed (paper)", PAPER["proposed"])):
        lines.append(f"| {label} | {p['params']:,} | | | {p['size_kb']} | {p['params'] / PAPER['ENet']['params']:.3f} |")
    return "\n".join(lines)


def prune_table(stages):
    lines = ["| stage of the run | parameters | GMACs | .keras KB | val ground IoU | val accuracy |", "|---|---|---|---|---|---|"]
    for key, label in (("before", "before pruning"), ("after_pruning", "right after pruning"),
                       ("after_finetune", "after fine-tuning")):
        if key in stages:
            r = stages[key]
            lines.append(f"| {label} | {r['total_params']:,} | {r['macs'] / 1e9:.3f} | {r['file_kb']} | "
                         f"{r['ground_iou']:.4f} | {r['accuracy']:.4f} |")
    return "\n".join(lines)


def export_table(exported):
    lines = ["| model | quant | pixel agreement with Keras | ground IoU Keras | ground IoU tflite | XNNPACK nodes | not delegated |",
             "|---|---|---|---|---|---|---|"]
    for key, label in RUNS:
        for quant, e in exported.get(key, {}).items():
            lines.append(f"| {label} | {quant} | {e['pixel_agreement']:.5f} | {e['ground_iou_keras']:.4f} | "
                         f"{e['ground_iou_tflite']:.4f} | {e['delegated']}/{e['nodes']} | "
                         f"{', '.join(e['not_delegated_ops']) or 'none'} |")
    return "\n".join(lines)


def size_text(size):
    if size == "512x256":
        return ("Input size: 512x256, the paper's (2:1, so CamVid's 480x360 frames are stretched sideways "
                "for the network; its mask is scored back at 480x360).")
    return (f"Input size: CamVid frames are 480x360; the CPU budget of this machine trains at {size}. "
            "`SIZE=512x256 bash experiments/camvid.sh` runs the paper's size with the same code.")


def augment_text(augment):
    if not augment:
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


def distill_text(r):
    text = f"The pruned model is trained as navseg-128 for {r['prune_epoch']} epochs, pruned, and fine-tuned for the rest"
    if r["teacher"]:
        text += (f" on the labels and on the soft masks of `{r['teacher']}` (navseg_keras.training.distill: "
                 f"weight {r['alpha']}, temperature {r['temperature']})")
    return text + "."


def targets(data, ratios):
    ious = {key: {tag: s["ground_iou"] for tag, s in tags.items()} for key, tags in data["evaluations"].items()}
    enet, pruned = ious["enet"]["best_keras"], ious["navseg_pruned"]["best_keras"]
    lines = [f"- navseg pruned vs ENet, ground IoU: {pruned:.4f} vs {enet:.4f} "
             f"({(pruned - enet) * 100:+.2f} points; target: within 1.0 point)"]
    skip = ious.get("navseg_skip_pruned", {}).get("best_keras")
    if skip is not None:
        lines.append(f"- navseg skip pruned vs navseg pruned, ground IoU: {skip:.4f} vs {pruned:.4f} "
                     f"({(skip - pruned) * 100:+.2f} points; target: at least the paper layout's)")
    lines += [f"- {key} int8 vs fp32 ground IoU: {(ious[key]['best_int8_tflite'] - ious[key]['best_keras']) * 100:+.2f} "
              "points (target: within 0.5)" for key in LABEL if "best_int8_tflite" in ious.get(key, {})]
    lines += [f"- {key} {quant} latency / ENet fp32 at {threads} thread(s): {ratio:.3f}"
              for (key, quant, threads), ratio in sorted(ratios.items()) if key.startswith("navseg")]
    return "\n".join(lines)


def markdown(data):
    r, prefix = data["recipe"], data["img_prefix"]
    t3, ratios = table3(data["profiles"])
    return f"""# Results on CamVid

All figures below were printed by one command, run on {data['machine']}, on {data['date']}, and are rendered
from what it kept (docs/reports/data/results.json; `python experiments/camvid_report.py --render-from` writes
this page again):

```
{data['command']}
```

It trains each model on CamVid train (367 frames), selects the checkpoint by validation ground
IoU and reports on CamVid val (101 frames; the test split is held out), scored at each label's own
resolution (480x360) whatever the input size. Ground is Road +
Pavement; Unlabelled pixels are void and excluded from the loss and every score. Training: Adam,
cosine schedule, batch 8, seed 0, the same {r['epochs']} epochs for every model (the pruned model's budget
includes its fine-tuning). {augment_text(r['augment'])} {extension_text(data['extended_from'], r['epochs'])}
{distill_text(r)} The paper's figures come from its own 150-image construction-site test
set and a Tesla K40: they are quoted beside ours, not comparable number for number.

These are the runs of the reproduction, under runs/, not the shipped files (a rerun never replaces those:
`python experiments/ship.py NAME` does, from runs/zoo); the shipped models' Tables 2 and 3 are
[paper_tables.md](paper_tables.md).

{size_text(r['size'])}

## Targets

{targets(data, ratios)}

## Table 2: accuracy on CamVid val

{table2(data['evaluations'])}

## Model size

{keras_sizes(data['complexity'])}

## Table 3: speed on LiteRT (XNNPACK, {data['machine']}, batch 1)

{t3}

Latencies are measured interleaved in one process after warm-up; peak RSS is each model alone
in a fresh process. "weights" counts stored values after batch-norm folding. "no AMX" rows come
from a second profile process run with `--no-amx` (on CPUs with Intel AMX only): XNNPACK's int8
AMX kernels are 64 output channels wide, and these networks' high-resolution layers have 4 to 16
(docs/reports/latency.md, "Why int8 needs `--no-amx` here"); their ratio is to that process's ENet fp32.

![latency and size](../img/{prefix}_profile.png)

## Export verification (CamVid val, all 101 frames)

{export_table(data['exports'])}

## Pruning: L1 filter pruning of stage 3 (128 to 64 channels) at epoch {data['pruning']['at_epoch']}

{prune_table(data['pruning']['stages'])}

![L1 distributions per stage before pruning](../img/{prefix}_l1_distributions.png)

Which filters to remove, and pruning against training the small model from scratch, over three seeds:
[pruning.md](pruning.md).

## Training curves

![training curves](../img/{prefix}_training_curves.png)

## Examples (navseg pruned, int8, CamVid val)

Green: ground found; red: ground missed; yellow: predicted ground that is not.

![overlays](../img/{prefix}_overlays.png)
"""


# ---- the plots ------------------------------------------------------------------------------------------------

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


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", help="experiments/camvid.sh's run folder (runs/camvid_512x256)")
    parser.add_argument("--command", help="the command that produced the runs")
    parser.add_argument("--out", help="the report (default: docs/reports/results.md under runs/, or docs/ with --publish)")
    parser.add_argument("--publish", action="store_true", help=PUBLISH_HELP)
    parser.add_argument("--render-from", metavar="JSON", help="write --out from the data a run kept; read no run")
    parser.add_argument("--img-prefix", default="camvid", help="file name prefix of the plots in docs/img/")
    parser.add_argument("--extended-from", type=int, default=0,
                        help="the epochs the runs had before an extension (experiments/camvid.sh's EXTENDED_FROM)")
    args = parser.parse_args()
    if args.render_from:
        from navseg_keras.lite.core.textfiles import InputError, read_json

        if not args.out:
            parser.error("--render-from needs --out, the page to write")
        try:
            Path(args.out).write_text(markdown(read_json(args.render_from, "--render-from")))
        except InputError as error:
            parser.error(str(error))
        return
    if not args.runs or not args.command:
        parser.error("--runs and --command are needed (or --render-from JSON to render kept data)")
    out = Path(args.out or docs_target(REPO, "docs/reports/results.md", args.publish))
    runs = Path(args.runs)
    data = collect(runs, args.command, args.extended_from, args.img_prefix)
    plots(runs, out.parent.parent / "img", args.img_prefix)  # docs/img, which the report links as ../img
    print(f"wrote {out} and {publish_report(out, markdown(data), data)}", file=sys.stderr)


if __name__ == "__main__":
    main()
