"""Fine-tuning a shipped model on a site's labelled frames, scored before and after on frames held back.

The labelled frames (the folder layout ``navseg-adapt import`` writes) are split, seeded, into
frames to train on and ``holdout`` of them held back (at least one, when there are three or
more). The parent model is fine-tuned as it is (``train.finetune_from``), at its own input size,
with :data:`RECIPE`; the adapted model is the last epoch's (the held-back frames score it, so
they do not choose it). The report gives ground IoU on the held-back frames before and after,
per frame, and overlays of the frames that changed most (before | after, errors coloured).
"""

import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from navseg_keras.lite.core.datasets import DatasetError, find_split, read_labels, read_rgb, validate_split
from navseg_keras.lite.core.errors import UserError
from navseg_keras.lite.masks.overlay import overlay
from navseg_keras.lite.scoring.scores import confusion_matrix, ground_iou, scores

# Measured on a building the parent never saw (docs/reports/adaptation.md): batches of 4 scored as well
# as batches of 8 in 60% of the time; freezing the encoder's front cost 2 points; 24 epochs of 20
# steps (the README's manual recipe had 8) took LR-ASPP's general model from 0.78 to 0.94-0.98 with
# ten frames (the range is the choice of frames), in about 3 minutes of training and export on 2 cores.
RECIPE = {"epochs": 24, "steps_per_epoch": 20, "learning_rate": 5e-4, "batch_size": 4, "freeze": []}
OVERLAYS = 4  # frames shown, those whose ground IoU changed most


class AdaptError(UserError):
    """A site folder or parent model that adaptation cannot use; the message names it."""


@dataclass
class Frames:
    train: list
    held: list


def split_frames(pairs, holdout, seed):
    """``pairs`` split into training and held-back frames (``holdout``: the share held back)."""
    if not 0 <= holdout < 1:
        raise AdaptError(f"--holdout {holdout}: give the share of frames held back for the before/after "
                         "score, in [0, 1)")
    count = len(pairs)
    held = 0 if holdout == 0 or count < 3 else max(1, round(count * holdout))
    order = np.random.default_rng(seed).permutation(count)
    chosen = set(order[:held].tolist())
    return Frames([p for i, p in enumerate(pairs) if i not in chosen], [p for i, p in enumerate(pairs) if i in chosen])


def _link(source, target):
    target.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(source, target)
    except OSError:  # another file system: copy
        shutil.copyfile(source, target)


def write_split_folder(frames, root, labels_file=None):
    """The frames as a folder dataset with train/ and val/ (val: the held-back frames, else the
    training frames), the masks as they are, with the site's ``labels.json`` if it has one."""
    if root.exists():
        shutil.rmtree(root)
    for split, pairs in (("train", frames.train), ("val", frames.held or frames.train)):
        for image, mask in pairs:
            _link(image, root / split / "images" / Path(image).name)
            _link(mask, root / split / "masks" / Path(mask).name)
    if labels_file is not None:
        shutil.copyfile(labels_file, root / "labels.json")


def _per_frame(predictor, pairs, split):
    """Per frame: (name, image RGB, labels, predicted mask, ground IoU); and the confusion total."""
    rows, total = [], np.zeros((2, 2), np.int64)
    for image_path, mask_path in pairs:
        image, labels = read_rgb(image_path), read_labels(mask_path, split)
        predicted = predictor.predict(image, output_size=labels.shape).mask
        cm = confusion_matrix(labels, predicted)
        total += cm
        rows.append((Path(image_path).stem, image, labels, predicted, float(ground_iou(cm))))
    return rows, total


def adapt(data_dir, parent, out, holdout=0.2, seed=0, recipe=None, threads=2, base=None):
    """Fine-tunes ``parent`` (.keras) on the site frames in ``data_dir``; writes ``out/adapted.keras``,
    ``out/adapt_report.json`` and ``.md`` and ``out/overlays/``; returns the report. ``base``: a recipe
    (``--config``) whose augmentation, class weights and optimizer settings the fine-tune keeps; its
    data, model and schedule are the site's and :data:`RECIPE`'s."""
    from navseg_keras.lite.recipe import Config, with_values
    from navseg_keras.model.io import load_keras_model
    from navseg_keras.model_files import load_predictor
    from navseg_keras.training.fit import train

    recipe = {**RECIPE, **(recipe or {})}
    parent, out = Path(parent), Path(out)
    if parent.suffix != ".keras":
        raise AdaptError(f"--model {parent}: fine-tuning needs the .keras model (the .tflite files are its exports)")
    try:
        site = find_split(f"folder:{data_dir}", "train")
        validate_split(site)
    except DatasetError as error:
        raise AdaptError(f"--data {data_dir}: {error}") from None
    height, width = load_keras_model(parent, compile=False).input_shape[1:3]
    frames = split_frames(site.pairs, holdout, seed)
    out.mkdir(parents=True, exist_ok=True)
    folder = out / "frames"
    labels_file = next((p for p in (Path(data_dir) / "train" / "labels.json", Path(data_dir) / "labels.json")
                        if p.is_file()), None)
    write_split_folder(frames, folder, labels_file)
    run = out / "run"
    site_values = {
        "data": {"dataset": f"folder:{folder}", "train_split": "train", "val_split": "val", "ground_ids": None,
                 "void_ids": None, "input_size": f"{width}x{height}", "train_limit": 0},
        "train": {"finetune_from": str(parent), "init_from": None, "run_dir": str(run), "epochs": recipe["epochs"],
                  "steps_per_epoch": recipe["steps_per_epoch"], "learning_rate": recipe["learning_rate"],
                  "batch_size": recipe["batch_size"], "seed": seed, "tensorboard": False,
                  "validate": False,  # adapt scores it itself
                  "freeze": list(recipe["freeze"]), "distribution": "none"},
        "prune": {"enabled": False}, "distill": {"teacher": None}}
    train(with_values(base or Config(), site_values))
    shutil.copyfile(run / "last.keras", out / "adapted.keras")
    report = {"parent": str(parent), "data": str(data_dir), "input_size": f"{width}x{height}",
              "frames": len(site.pairs), "trained_on": [Path(p[0]).name for p in frames.train],
              "held_back": [Path(p[0]).name for p in frames.held], "recipe": recipe, "seed": seed}
    if frames.held:
        held = find_split(f"folder:{folder}", "val")
        before, before_cm = _per_frame(load_predictor(parent, threads, announce=False), held.pairs, held)
        after, after_cm = _per_frame(load_predictor(out / "adapted.keras", threads, announce=False), held.pairs, held)
        report["ground_iou_before"] = round(float(scores(before_cm)["ground_iou"]), 4)
        report["ground_iou_after"] = round(float(scores(after_cm)["ground_iou"]), 4)
        report["per_frame"] = [{"frame": b[0], "before": round(b[4], 4), "after": round(a[4], 4)}
                               for b, a in zip(before, after, strict=True)]
        _write_overlays(before, after, out / "overlays")
    (out / "adapt_report.json").write_text(json.dumps(report, indent=2))
    (out / "adapt_report.md").write_text(format_report(report))
    return report


def _write_overlays(before, after, folder):
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    changed = sorted(range(len(before)), key=lambda i: -abs(after[i][4] - before[i][4]))[:OVERLAYS]
    for i in changed:
        name, image, labels, predicted, iou = before[i]
        side = np.hstack([overlay(image, predicted, labels), overlay(image, after[i][3], labels)])
        cv2.imwrite(str(folder / f"{name}_before_{iou:.3f}_after_{after[i][4]:.3f}.png"),
                    cv2.cvtColor(side, cv2.COLOR_RGB2BGR))


def format_report(report):
    lines = [f"# Site adaptation of {report['parent']}", "",
             f"{report['frames']} labelled frames from `{report['data']}`, at {report['input_size']}: "
             f"{len(report['trained_on'])} trained on, {len(report['held_back'])} held back. Recipe: "
             f"{report['recipe']['epochs']} epochs of {report['recipe']['steps_per_epoch']} batches of "
             f"{report['recipe']['batch_size']}, learning rate {report['recipe']['learning_rate']}, seed {report['seed']}.", ""]
    if "ground_iou_before" in report:
        lines += [f"Ground IoU on the held-back frames: {report['ground_iou_before']:.4f} before, "
                  f"{report['ground_iou_after']:.4f} after.", "", "| frame | before | after |", "|---|---|---|"]
        lines += [f"| {row['frame']} | {row['before']:.4f} | {row['after']:.4f} |" for row in report["per_frame"]]
    else:
        lines.append("No frame was held back (fewer than 3 frames, or --holdout 0): no before/after score.")
    return "\n".join(lines) + "\n"
