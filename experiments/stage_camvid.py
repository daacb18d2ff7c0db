"""Stages the trained CamVid models and their zoo entries as candidates in runs/zoo (experiments/ship.py
checks them, merges the entries into saved_models/zoo.yaml and renders the cards).

    python experiments/stage_camvid.py --runs runs/camvid_512x256 --command "..." [--only navseg_skip_pruned]
    python experiments/stage_camvid.py --runs runs/camvid_512x256 --only navseg_pruned \
        --run navseg_pruned=runs/camvid_512x256/navseg_pruned_from_trained --command "..."

Every figure in an entry is read from the run's metrics.json and evaluation reports, and the int8 file's
scores on the general mix's other val splits are measured here (2 minutes a model); a pruned
model's title says how it was pruned and taught, from the run's config.yaml.
"""

import argparse
import json
import shutil
import zipfile
from pathlib import Path

import yaml

from navseg_keras.lite.recipe import load_config, to_dict
from navseg_keras.lite.zoo import entries as zoo_entries

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
# (card and file name, title); None: a pruned model, titled from its run's config (pruned_title).
MODELS = (("navseg_pruned", None),
          ("navseg128", "navseg-128, the paper's Table 1 network"),
          ("enet", "ENet (Paszke et al. 2016), the paper's baseline"),
          ("navseg_skip_pruned", None))
PURPOSES = {"navseg_pruned": "paper reproduction", "navseg128": "paper reproduction", "enet": "paper reproduction",
            "navseg_skip_pruned": "research control"}
# The config file each card's model was trained with (configs/; train --config NAME trains it).
CONFIGS = {"navseg_pruned": "camvid512_navseg_pruned", "navseg128": "camvid512_navseg128",
           "enet": "camvid512_enet", "navseg_skip_pruned": "camvid512_navseg_skip_pruned"}


def pruned_from(config):
    """The trained model a run pruned before its first epoch (``train.init_from``), or None."""
    prune = config.get("prune", {})
    return config["train"]["init_from"] if prune.get("enabled") and prune["epoch"] == 0 else None


def pruned_title(config):
    """What a pruned run did, in the words of its ``config.yaml``."""
    decoder = " with the skip decoder (not the paper's)," if config["model"].get("decoder") == "skip" else ""
    prune, teacher = config["prune"], config["distill"]["teacher"]
    start = (f"navseg-128{decoder} trained, then" if pruned_from(config)
             else f"navseg-128{decoder} trained for {prune['epoch']} epochs, then")
    taught = ("the model before pruning" if teacher == "before_prune"
              else "ENet" if teacher and "enet" in Path(teacher).parent.name + Path(teacher).name
              else teacher)
    fine_tune = f"fine-tuned with {taught} as distillation teacher" if teacher else "fine-tuned on the labels"
    return f"{start} pruned to 64 channels in stage 3 by L1, {fine_tune}"


def entry(name, title, run, command, config, general_mix):
    """The zoo entry of a CamVid model: every figure from the run's metrics.json and evaluation reports,
    and ``general_mix`` (``{dataset: int8 ground IoU}`` on the general mix's val splits)."""
    metrics = json.loads((run / "metrics.json").read_text())
    source = pruned_from(config)
    epochs = (f"{metrics['epochs']} epochs of fine-tuning after pruning `{source}`" if source
              else f"{metrics['epochs']} epochs")
    scores = zoo_entries.camvid_scores(
        *(json.loads((run / folder / "report.json").read_text())["scores"]
          for folder in ("eval_best_keras", "eval_best_int8_tflite")))
    # A CamVid card also states the int8 file on the general mix's other domains (never trained on):
    # measured here by the evaluation experiments/ship.py re-measures it with.
    for dataset, iou in general_mix.items():
        if dataset != "camvid":
            scores["int8"][dataset] = {"ground_iou": round(iou, 4)}
    augmented = config["data"].get("augment", {}).get("enabled", False)
    return zoo_entries.entry(
        name, title, PURPOSES[name], ("int8",), metrics["complexity"], config["data"]["input_size"], ["camvid"],
        f"configs/{CONFIGS[name]}.yaml", command, zoo_entries.camvid_about(epochs, augmented), zoo_entries.CAMVID_USE,
        "camvid", scores)


def main():
    from navseg_keras.evaluate import rescore
    from navseg_keras.model.io import load_keras_model

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", required=True)
    parser.add_argument("--command", required=True)
    parser.add_argument("--out", default=str(REPO / "runs" / "zoo"),
                        help="where the candidates go; experiments/ship.py NAME checks one and ships it")
    parser.add_argument("--only", nargs="+", choices=[name for name, _ in MODELS],
                        help="stage these runs only")
    parser.add_argument("--run", action="append", default=[], metavar="NAME=RUN_DIR",
                        help="the run folder of one model (default: RUNS/NAME)")
    args = parser.parse_args()
    runs, out = Path(args.runs), Path(args.out)
    run_of = dict(item.split("=", 1) for item in args.run)
    if unknown := set(run_of) - {name for name, _ in MODELS}:
        parser.error(f"--run names {sorted(unknown)}; the cards are {[name for name, _ in MODELS]}")
    out.mkdir(parents=True, exist_ok=True)
    for name, title in MODELS:
        if args.only and name not in args.only:
            continue
        run = Path(run_of.get(name, runs / name))
        config = to_dict(load_config(run / "config.yaml"))  # the run's resolved recipe, through the one loader
        title = title or pruned_title(config)
        # Without the optimizer state (two Adam moments per weight): a third of the file.
        _save_unless_unchanged(load_keras_model(run / "best.keras", compile=False), out / f"{name}.keras")
        shutil.copy(run / "tflite" / "best_int8.tflite", out / f"{name}_int8.tflite")
        general_mix = rescore(out / f"{name}_int8.tflite", "general", REPO, SHARED, threads=2)
        (out / f"{name}.yaml").write_text(yaml.safe_dump(entry(name, title, run, args.command, config, general_mix),
                                                         sort_keys=False, width=100))
        print(f"staged {name} in {out} (python experiments/ship.py {name} ships it)")


def _save_unless_unchanged(model, path):
    """Saves ``model`` to ``path`` unless the file there holds the same config and weights: a
    rerun then leaves the committed binary alone (a .keras file also records when it was saved)."""
    fresh = path.with_name(path.name + ".new.keras")
    model.save(fresh)

    def members(file):
        with zipfile.ZipFile(file) as archive:
            return [(i.filename, i.CRC) for i in archive.infolist() if i.filename != "metadata.json"]

    if path.exists() and members(path) == members(fresh):
        fresh.unlink()
    else:
        fresh.replace(path)


if __name__ == "__main__":
    main()
