"""Label-free adaptation on a domain the parent never saw, measured as a user runs it: docs/reports/label_free.md.

    python experiments/label_free.py --report docs/reports/label_free.md      # runs, then writes the page and its data
    python experiments/label_free.py --render-from docs/reports/data/label_free.json --report docs/reports/label_free.md

Runs ``navseg adapt self`` on the site's unlabelled frames (the parent and teachers that never saw it),
``navseg adapt export``, then scores the adapted int8 file and the parent's int8 file by the evaluation
the zoo's cards state (``navseg evaluate --datasets-from configs/general_data.yaml --split val``). Each
step's result is kept under ``--out`` with the SHA-256 of the files it came from and its settings
(navseg_keras.lite.core.provenance): a rerun redoes only what changed, a killed run goes on.
"""

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

from navseg_keras.lite.cli import add_report_flags, measure_or_render
from navseg_keras.lite.core.outputs import folded, shown_path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
MODELS = REPO / "saved_models"
DOMAINS = {"camvid": "CamVid val", "lums_campus": "LUMS val", "dhcn_indoor": "DHCN val"}


def run_printing(command):
    """Runs ``command``, echoing its output as it comes; returns the output, or stops naming the command."""
    print("$", " ".join(command), flush=True)
    process = subprocess.Popen(command, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    for line in process.stdout:
        print(line, end="", flush=True)
        lines.append(line)
    if process.wait() != 0:
        raise SystemExit(f"{' '.join(command[:4])} ... failed (exit {process.returncode}); its output is above")
    return "".join(lines)


def adapt_and_export(args, run):
    """``navseg adapt self`` then ``export`` into ``run``: the adapted int8 file, what adapt printed, seconds."""
    if run.exists():  # a run of other inputs or one killed midway: adapt self starts from nothing
        shutil.rmtree(run)
    start = time.perf_counter()
    printed = run_printing([sys.executable, "-m", "navseg_keras.adapt", "self", "--source", args.source,
                            "--model", args.parent, "--out", str(run), "--teacher", *args.teachers,
                            "--frames", str(args.frames), "--threads", str(args.threads)])
    run_printing([sys.executable, "-m", "navseg_keras.adapt", "export", "--run", str(run)])
    report = json.loads((run / "adapt_report.json").read_text())
    return {"seconds": round(time.perf_counter() - start),
            "printed": [line for line in printed.splitlines() if line.startswith(("pseudo-labelled", "guard on"))],
            "label_free": report["label_free"]}


def measure(args):
    from navseg_keras.evaluate import rescore
    from navseg_keras.lite.core.machine import machine_line
    from navseg_keras.lite.core.provenance import content_key, load_current, save_keyed

    out = Path(args.out).resolve()  # the commands run from the repository
    out.mkdir(parents=True, exist_ok=True)
    key = content_key([args.parent, *args.teachers], source=args.source, frames=args.frames, threads=args.threads)
    adapted = load_current(out / "adapt.result.json", key)
    if adapted is None:
        adapted = adapt_and_export(args, out / "run")
        save_keyed(out / "adapt.result.json", key, adapted)
    scores = {}
    parent_int8 = str(Path(args.parent).with_name(Path(args.parent).stem + "_int8.tflite"))
    for name, model in (("parent", parent_int8), ("label-free", str(out / "run" / "export" / "adapted_int8.tflite"))):
        data = REPO / "configs" / "general_data.yaml"
        key = content_key([model, data], evaluation="general val litert")
        result = load_current(out / f"eval_{name}.result.json", key)
        if result is None:
            result = rescore(model, "general", REPO, SHARED, args.threads)
            save_keyed(out / f"eval_{name}.result.json", key, result)
        scores[name] = {"model": model, "ground_iou": result}
    for row in scores.values():
        row["model"] = relative(row["model"])
    return {"date": time.strftime("%Y-%m-%d"), "machine": machine_line(), "parent": relative(args.parent),
            "teachers": [relative(t) for t in args.teachers], "source": relative(args.source), "frames": args.frames,
            "threads": args.threads, "out": relative(out), "adapt": adapted, "scores": scores}


def relative(path):
    return shown_path(path, REPO)


def markdown(data):
    """The page, every figure from ``data`` (what :func:`measure` returned)."""
    parent, teachers, out = data["parent"], data["teachers"], data["out"]
    site = next(d for d in DOMAINS if d in data["source"])
    before, after = (data["scores"][n]["ground_iou"] for n in ("parent", "label-free"))
    guard = data["adapt"]["label_free"]["guard"]
    loss = {d: (before[d] - after[d]) * 100 for d in DOMAINS}
    lines = [
        f"# Label-free adaptation on a domain the model never saw ({DOMAINS[site].split()[0]})", "",
        f"{data['date']}, {data['machine']}. The parent is `{parent}`, which never saw {DOMAINS[site].split()[0]}; "
        f"the site video is {data['adapt']['label_free']['frames']} of its train images, no labels; the teachers "
        f"are {', '.join(f'`{t}`' for t in teachers)}, mirrored and averaged. Scored on its val split (frames the "
        "adaptation did not see) and on the two domains the parent learned, by the evaluation the zoo's cards "
        "state.", "",
        "```bash",
        f"python experiments/label_free.py --out {out} --report docs/reports/label_free.md",
        "```", "",
        "which runs, keeping each step's result with the hashes of the files it came from:", "",
        "```bash",
        f"navseg adapt self --source {data['source']} --model {parent} --out {out}/run \\",
        f"  --teacher {' '.join(teachers)} --frames {data['frames']} --threads {data['threads']}",
        f"navseg adapt export --run {out}/run",
        f"navseg evaluate --model {out}/run/export/adapted_int8.tflite --datasets-from configs/general_data.yaml "
        "--split val",
        f"navseg evaluate --model {data['scores']['parent']['model']} --datasets-from "
        "configs/general_data.yaml --split val",
        "```", "",
        "What adapt printed:", "", "```", *data["adapt"]["printed"],
        f"frames to int8 file: {data['adapt']['seconds']} s", "```", "",
        "| int8, ground IoU | " + " | ".join(DOMAINS[d] + (" (unseen)" if d == site else "") for d in DOMAINS) + " |",
        "|---|" + "---|" * len(DOMAINS),
        f"| parent, `{Path(data['scores']['parent']['model']).name}` | "
        + " | ".join(f"{before[d]:.4f}" for d in DOMAINS) + " |",
        f"| label-free, `{out}/run/export/adapted_int8.tflite` | " + " | ".join(f"{after[d]:.4f}" for d in DOMAINS)
        + " |", "",
        f"What it says: on the unseen domain the label-free model is {abs(loss[site]):.1f} points "
        f"{'worse' if loss[site] > 0 else 'better'} than its parent, and on the domains it learned it moved by "
        + ", ".join(f"{-loss[d]:+.1f} ({DOMAINS[d].split()[0]})" for d in DOMAINS if d != site)
        + f" points. The guard let it through: the student stayed close to its parent ({guard['agreement_with_parent']} "
        f"agreement on the site's frames) and grew surer of itself (boundary confidence {guard['confidence'][0]} to "
        f"{guard['confidence'][1]}), which a guard on sanity cannot tell from a gain. With teachers no stronger than "
        "the student on the site, self-training confirms their mistakes. It took "
        f"{data['adapt']['seconds'] / 60:.1f} minutes from frames to int8 file, against a 5-minute target. The next "
        "steps the numbers point to: a teacher stronger than the student on the site, a guard that checks agreement "
        "with the teachers on the frames held out of the fine-tuning, and fewer epochs.", ""]
    return "\n".join(folded(lines))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parent", default=str(MODELS / "navseg_general_without_dhcn.keras"),
                        help="the .keras model adapted (its _int8.tflite beside it is the one scored before)")
    parser.add_argument("--teachers", nargs="+", default=[str(MODELS / "navseg_general_without_dhcn_int8.tflite"),
                                                          str(MODELS / "lraspp_general_without_dhcn_int8.tflite")],
                        help="the models whose confident pixels become the labels")
    parser.add_argument("--source", default=str(SHARED / "datasets" / "dhcn_indoor" / "train" / "images"),
                        help="the site's frames (a video or an image folder)")
    parser.add_argument("--frames", type=int, default=300, help="site frames pseudo-labelled")
    parser.add_argument("--threads", type=int, default=2, help="threads for the teachers, training and scoring")
    parser.add_argument("--out", default="runs/self/dhcn", help="folder for the run and each step's kept result")
    add_report_flags(parser, "docs/reports/label_free.md")
    measure_or_render(parser.parse_args(), parser, measure, markdown)


if __name__ == "__main__":
    main()
