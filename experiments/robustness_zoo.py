"""The shipped models under corruption, measured and written as docs/reports/robustness.md.

    python experiments/robustness_zoo.py --report docs/reports/robustness.md      # runs, then writes the page and its data
    python experiments/robustness_zoo.py --render-from docs/reports/data/robustness.json --report docs/reports/robustness.md

Runs the corruption benchmark (``python -m navseg_keras.robustness``) on the shipped int8 files, one
process, every model given the same corrupted pixels, and writes the page from its robustness.json. The
run's result is kept under ``--out`` with the SHA-256 of every model file and its settings
(navseg_keras.lite.core.provenance): a rerun on the same files writes the page without measuring again.
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from navseg_keras.lite.cli import add_report_flags, measure_or_render
from navseg_keras.lite.core.outputs import folded, shown_path
from navseg_keras.lite.scoring.corruption_benchmark import results_from_json, summary_tables
from navseg_keras.lite.scoring.corruptions import UNSEEN

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
MODELS = ["enet_int8", "navseg128_int8", "navseg_pruned_int8", "navseg_skip_pruned_int8", "navseg_general_int8",
          "navseg128_general_int8", "lraspp_general_int8"]
# What a site robot asks of the pruned models (the CamVid one of Table 1 and the recommended general one).
# (target, the figure shown for a model's result, or None, and whether the result meets it given ENet's)
TARGETS = [("mean over severities 1-5 >= 0.88", lambda r: r["summary"]["corrupted_miou"], lambda v, r, enet: v >= 0.88),
           ("mean over severities 1-3 >= 0.92", lambda r: r["summary"]["corrupted_miou_severity_1-3"],
            lambda v, r, enet: v >= 0.92),
           ("low light at severity 3 >= 0.90", lambda r: r["corruptions"]["low_light"][3]["ground_iou"],
            lambda v, r, enet: v >= 0.90),
           ("at least ENet's at every severity", lambda r: None,
            lambda v, r, enet: all(r["summary"]["severity_miou"][k] >= e
                                   for k, e in enet["summary"]["severity_miou"].items()))]
TARGET_MODELS = ("navseg_pruned_int8", "navseg_general_int8")


def relative(path):
    return shown_path(path, REPO)


def zoo_rows(models):
    """Each model file's card and the datasets its model learned from, from saved_models/zoo.yaml."""
    from navseg_keras.lite.zoo.catalog import load_zoo

    zoo = load_zoo(REPO / "saved_models")
    rows = {}
    for name, path in models.items():
        entry = next((m for m in zoo.models if Path(path).name in m.files), None)
        rows[name] = {"file": relative(path),
                      "card": f"saved_models/{entry.name}.md" if entry else None,
                      "learned_from": [zoo.datasets[d].title for d in entry.data] if entry else None}
    return rows


def settings(args):
    return {"data": args.data, "split": "val", "images": args.images, "corruptions": "all", "severities": "1-5",
            "seed": 0, "threads": args.threads}


def benchmark_command(args):
    """The robustness command's arguments, as the page shows them (paths from the repository)."""
    return ["-m", "navseg_keras.robustness", "--models", *(relative(m) for m in args.models),
            "--data", relative_spec(args.data), "--split", "val", "--images", str(args.images), "--corruptions", "all",
            "--severities", "1-5", "--out", relative(args.out), "--threads", str(args.threads)]


def kept_run(args, minutes):
    """What the page needs of the benchmark's robustness.json in ``--out``, with where and how long it ran."""
    from navseg_keras.lite.core.machine import machine_line

    payload = json.loads((Path(args.out) / "robustness.json").read_text())
    return {"command": "python " + " ".join(benchmark_command(args)), "minutes": minutes,
            "date": time.strftime("%Y-%m-%d"), "machine": machine_line(), "baseline": payload["baseline"],
            "severities": payload["severities"], "images": payload["images"], "data": relative_spec(args.data),
            "threads": args.threads, "models": zoo_rows(payload["models"]),
            "results": {name: {"clean": {"ground_iou": r["clean"]["ground_iou"]},
                               "corruptions": {c: {s: {"ground_iou": cell["ground_iou"]} for s, cell in by.items()}
                                               for c, by in r["corruptions"].items()}}
                        for name, r in payload["results"].items()}}


def measure(args):
    """The benchmark's result for these model files and settings: kept, or run now and kept."""
    from navseg_keras.lite.core.provenance import content_key, load_current, save_keyed

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    key = content_key(args.models, **settings(args))
    run = load_current(out / "benchmark.result.json", key)
    if run is None:
        command = benchmark_command(args)
        print("$ python", " ".join(command), flush=True)
        start = time.perf_counter()
        subprocess.run([sys.executable, *command], cwd=REPO, check=True)
        run = kept_run(args, round((time.perf_counter() - start) / 60))
        save_keyed(out / "benchmark.result.json", key, run)
    if args.report:  # the page's heat map, beside the page's other images
        from navseg_keras.lite.scoring.corruption_benchmark import plot_heatmap

        severities, results = results_from_json(run)
        plot_heatmap(results, severities, Path(args.report).parent.parent / "img" / "robustness_shipped.png")
    return run


def relative_spec(spec):
    kind, _, path = spec.partition(":")
    return f"{kind}:{relative(path)}"


def _f(value, digits=4):
    return f"{value:.{digits}f}"


def _points(a, b):
    return f"{(a - b) * 100:+.1f}"


def what_it_says(results):
    """The page's reading of the tables, every figure from ``results``."""
    summary = {name: r["summary"] for name, r in results.items()}
    bullets = []
    enet = "enet_int8" if "enet_int8" in results else None
    best = max(summary, key=lambda n: summary[n]["corrupted_miou"])
    s = summary[best]
    text = (f"**{best}** is the most robust of these files: corrupted mIoU {_f(s['corrupted_miou'])}, relative "
            f"robustness {_f(s['relative_robustness'], 3)}")
    if enet and best != enet:
        text += f" (ENet {_f(summary[enet]['corrupted_miou'])}, {_f(summary[enet]['relative_robustness'], 3)})"
    bullets.append(text + ".")
    if enet:
        for name in ("navseg128_int8", "navseg_pruned_int8", "navseg_general_int8"):
            if name not in summary:
                continue
            levels, base = summary[name]["severity_miou"], summary[enet]["severity_miou"]
            ahead = [k for k in levels if levels[k] >= base[k]]
            behind = [k for k in levels if k not in ahead]
            worst = max(levels)
            if not behind:
                verdict = "at least ENet's at every severity"
            elif not ahead:
                verdict = "behind ENet at every severity"
            else:
                verdict = (f"ahead of ENet at severities {', '.join(map(str, ahead))} and behind at "
                           f"{', '.join(map(str, behind))}")
            bullets.append(f"{name} is {verdict} (severity {worst}: {_f(levels[worst])} against "
                           f"{_f(base[worst])}).")
    for name in ("navseg_general_int8", "navseg_pruned_int8"):
        if name in results:
            per = {c: sum(cell["ground_iou"] for cell in by.values()) / len(by)
                   for c, by in results[name]["corruptions"].items()}
            weakest = sorted(per, key=per.get)[:3]
            bullets.append(f"Where {name} is weakest: " + ", ".join(f"{c} ({_f(per[c])})" for c in weakest) + ".")
    pairs = [("navseg_general_int8", "navseg128_general_int8",
              "what pruning stage 3 to half costs once both have seen the mix (the same fine-tuning, unpruned)"),
             ("navseg_general_int8", "navseg128_int8", "the general model against the CamVid navseg-128 it was "
                                                       "pruned from"),
             ("navseg_general_int8", "lraspp_general_int8", "the general model against the light peer on the same mix")]
    for a, b, what in pairs:
        if a in summary and b in summary:
            bullets.append(f"{what[0].upper() + what[1:]}: {a} {_points(summary[a]['corrupted_miou'], summary[b]['corrupted_miou'])}"
                           f" points corrupted mIoU against {b} ({_f(summary[a]['corrupted_miou'])} vs "
                           f"{_f(summary[b]['corrupted_miou'])}), {_points(results[a]['clean']['ground_iou'], results[b]['clean']['ground_iou'])} clean.")
    return [f"- {b}" for b in bullets]


def targets_table(results):
    names = [n for n in TARGET_MODELS if n in results]
    enet = results.get("enet_int8")
    if not names or enet is None:
        return []
    lines = ["| target | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for label, figure, met in TARGETS:
        cells = []
        for name in names:
            value = figure(results[name])
            shown = f"{_f(value)}, " if value is not None else ""
            cells.append(shown + ("met" if met(value, results[name], enet) else "not met"))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def markdown(data):
    """The page, every figure from ``data`` (what :func:`measure` returned)."""
    severities, results = results_from_json(data)
    models = data["models"]
    listed = ["| name in the tables | file | card | learned from |", "|---|---|---|---|"] + [
        f"| {name} | `{row['file']}` | [{Path(row['card']).stem}](../../{row['card']}) | {' + '.join(row['learned_from'])} |"
        if row["card"] else f"| {name} | `{row['file']}` | not in the zoo | |" for name, row in models.items()]
    threads = f"{data['threads']} thread{'s' if data['threads'] > 1 else ''}"
    lines = [
        "# Robustness: ground IoU under corruptions a site robot meets", "",
        "What it shows: how the shipped models hold up when the frames are corrupted, with the 15 + 4 corruptions "
        "of ImageNet-C / Cityscapes-C (Hendrycks and Dietterich 2019; Kamann and Rother 2020) and seven of a ground "
        f"robot's own, each at severities {severities[0]} to {severities[-1]}, on {data['images']} of CamVid val's "
        f"frames, LiteRT int8, {threads}. {data['date']}, {data['machine']}, {data['minutes']} "
        "minutes.", "",
        "```bash",
        'pip install -e ".[robustness]"     # imagecorruptions-imaug (the maintained fork) and matplotlib',
        "python experiments/robustness_zoo.py --report docs/reports/robustness.md",
        "```", "",
        "which runs, and keeps with the SHA-256 of every model file:", "",
        "```bash", data["command"], "```", "",
        "Every image is read once, corrupted once per (corruption, severity) with a seed per image, and given to "
        "every model; scores are at each label's own resolution (480x360), void pixels excluded. The geometric "
        "corruptions warp the label with the image, and the pixels they bring in from outside the frame are void. "
        "The files scored:", "", *listed, "",
        "## The result", "",
        *summary_tables(results, severities), "",
        "Corrupted mIoU is the mean ground IoU over every corruption and severity; relative is corrupted / clean; "
        f"mCE is the mean over corruptions of the summed error (1 - IoU) over the severities, normalised by "
        f"{data['baseline']}'s; unseen are the families the training augmentation leaves out ("
        + ", ".join(sorted(UNSEEN)) + "). The command's own robustness.md under its `--out` adds each model's "
        "table per severity with the worst-image p10.", "",
        "![ground IoU per corruption and severity](../img/robustness_shipped.png)", "",
        "What it says:", "", *what_it_says(results), "",
        "## Targets for the pruned models", "",
        *targets_table(results), "",
        "## The general models: what pruning costs on the mix", "",
        "navseg_general is the CamVid navseg_pruned fine-tuned on the general mix; navseg128_general is the "
        "unpruned navseg-128 given the same fine-tuning (`configs/general_navseg128.yaml`, `bash "
        "experiments/general_robustness.sh` trains it when runs/ lacks it). The rows of the two above, with "
        "lraspp_general's, are the comparison: the bullets under the result say what it shows.", "",
        "## Training for these conditions", "",
        "`navseg_keras/data/augment.py` adds, on by default in every real-data config, a dusk-to-night exposure "
        "draw (`data.augment.dark_probability`, `dark_gain_min`, `dark_gamma_max`), colour temperature, sensor "
        "noise (`noise_probability`, `noise_std`), Gaussian blur, JPEG compression, and a camera roll and pitch as "
        "one projective warp applied to image and labels alike (`warp_probability`, `roll_degrees`, `pitch`; the "
        "border it brings in is void), beside the paper's scale and crop, flip and colour jitter. Each key set to 0 "
        "turns its augmentation off. The unseen families above stay out of training. Its cost in training speed: "
        "`python bench/train_speed.py --size 512x256 --batch 8 --steps 4 --rounds 6 --skip-models`. The "
        "quickstart (`configs/quickstart.yaml`) keeps to the paper's augmentation: on its 20 epochs the rest "
        "costs clean accuracy.", ""]
    return "\n".join(folded(lines))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=[str(REPO / "saved_models" / f"{m}.tflite") for m in MODELS],
                        help="the .tflite files scored (default: the shipped CamVid and general int8 files)")
    parser.add_argument("--data", default=f"camvid:{SHARED / 'datasets' / 'camvid'}", help="the dataset, KIND:PATH")
    parser.add_argument("--images", type=int, default=50, help="val frames scored, evenly spaced")
    parser.add_argument("--threads", type=int, default=1, help="threads per model")
    parser.add_argument("--out", default=str(REPO / "runs" / "robustness_zoo"), help="folder for the run and its kept result")
    add_report_flags(parser, "docs/reports/robustness.md")
    measure_or_render(parser.parse_args(), parser, measure, markdown)

if __name__ == "__main__":
    main()
