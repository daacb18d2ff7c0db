"""The paper's decoder against the skip decoder, trained over seeds on one recipe: docs/reports/skip_decoder.md.

    python experiments/decoder_seeds.py [--config NAME] [--seeds 0,1] [--set KEY=VALUE ...] [--out runs/decoder_seeds]
                                        [--publish docs/reports/skip_decoder.md#decoder_seeds]
    python experiments/decoder_seeds.py --render-from docs/reports/data/decoder_seeds.json   # that table again

Each decoder (``model.decoder``: ``enet``, the paper's unpooling decoder, and ``skip``) is trained once per
seed by ``navseg_keras.train`` with ``--config`` (default: the recipe's defaults, the quickstart: navseg-128 on
the synthetic site scenes) and the ``--set`` overrides, into ``OUT/DECODER_seedN``; a rerun resumes or reuses each run (the
training command's own run folder). The table gives each run's validation ground IoU (the run's
metrics.json: its best checkpoint on the val split) and the skip decoder's difference, seed by seed.
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from navseg_keras.lite.cli import (
    add_publish_flag,
    check_publish_target,
    printed_from_kept_data,
    publish_table,
)

DECODERS = (("enet", "paper layout"), ("skip", "skip decoder"))


def render(data):
    """The table of a run's kept data, Markdown."""
    seeds = data["seeds"]
    runs = {(r["decoder"], r["seed"]): r for r in data["runs"]}
    overrides = ", ".join(f"`{s}`" for s in data["settings"]) or "none"
    recipe = f"the config {data['config']}" if data.get("config") else "the recipe's defaults (the quickstart)"
    lines = [f"Printed by `{data['command']}` on {data['machine']}, {data['date']}: `navseg_keras.train` with "
             f"{recipe} and the overrides {overrides}, once per decoder and seed; validation ground IoU of "
             "each run's best checkpoint:", "",
             "| decoder | parameters | " + " | ".join(f"seed {s}" for s in seeds) + " | mean |",
             "|---|---|" + "---|" * (len(seeds) + 1)]
    for decoder, label in DECODERS:
        ious = [runs[(decoder, s)]["ground_iou"] for s in seeds]
        lines.append(f"| {label} | {runs[(decoder, seeds[0])]['params']:,} | "
                     + " | ".join(f"{v:.4f}" for v in ious) + f" | {np.mean(ious):.4f} |")
    gaps = [(runs[("skip", s)]["ground_iou"] - runs[("enet", s)]["ground_iou"]) * 100 for s in seeds]
    lines.append("| skip - paper, points | | " + " | ".join(f"{g:+.2f}" for g in gaps) + f" | {np.mean(gaps):+.2f} |")
    return "\n".join(lines) + "\n"


def train(decoder, seed, config, settings, run_dir):
    command = [sys.executable, "-m", "navseg_keras.train", *(["--config", config] if config else []),
               "--set", f"model.decoder={decoder}",
               "--set", f"train.seed={seed}", "--set", f"train.run_dir={run_dir}"]
    for setting in settings:
        command += ["--set", setting]
    print("$", " ".join(command[1:]), flush=True)
    subprocess.run(command, check=True)
    metrics = json.loads((run_dir / "metrics.json").read_text())
    return {"decoder": decoder, "seed": seed, "ground_iou": metrics["val"]["ground_iou"],
            "accuracy": metrics["val"]["accuracy"], "epochs": metrics.get("epochs"),
            "params": metrics["complexity"]["total_params"]}


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is trained
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", help="the run config every run starts from (navseg_keras.train --config)")
    parser.add_argument("--seeds", default="0,1", help="comma-separated training seeds")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a recipe override every run takes (navseg_keras.train --set)")
    parser.add_argument("--out", default="runs/decoder_seeds", help="folder of the runs")
    add_publish_flag(parser, "docs/reports/skip_decoder.md#decoder_seeds")
    args = parser.parse_args()
    check_publish_target(parser, args.publish)  # before the hours of training, not after them
    try:
        seeds = [int(s) for s in args.seeds.split(",")]
    except ValueError:
        parser.error(f"--seeds expects numbers such as 0,1; got {args.seeds!r}")
    from navseg_keras.lite.core.machine import machine_line

    runs = [train(decoder, seed, args.config, args.set, Path(args.out) / f"{decoder}_seed{seed}")
            for decoder, _ in DECODERS for seed in seeds]
    data = {"command": "python experiments/decoder_seeds.py " + " ".join(sys.argv[1:]), "machine": machine_line(),
            "date": time.strftime("%Y-%m-%d"), "seeds": seeds, "config": args.config, "settings": args.set,
            "runs": runs}
    publish_table(render, data, args.publish)


if __name__ == "__main__":
    main()
