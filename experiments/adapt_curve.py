"""How much a few labelled frames of a new place lift a model, by selection strategy and frame count.

    python experiments/adapt_curve.py --parent saved_models/navseg_pruned.keras \
        --selector saved_models/navseg_pruned_int8.tflite --domain folder:../shared/datasets/dhcn_indoor \
        --ground-ids 1 --void-ids 255 --counts 5,10,20,50 --seeds 0,1,2 \
        --strategies random,even,spread_uncertain --out runs/adapt_curve

For every strategy, frame count and seed it does what a user does with navseg-adapt: ``select``
picks the frames from the domain's train images with the selector model
(navseg_keras.lite.labelling.selection), their labels are the domain's own masks (a user's corrected
pre-labels), ``train`` fine-tunes the parent on all of them with the measured recipe
(navseg_keras.training.site_finetune, ``holdout=0``), and the adapted model is scored on the
domain's val split at the labels' resolution, beside the parent. A cell whose result.json was made
from the same parent file (its SHA-256), recipe, strategy, count and seed is not run again, so a
killed run resumes; anything else is redone (navseg_keras.lite.core.provenance). With ``--export`` each adapted model is also exported
to int8 as ``navseg-adapt export`` does (calibrated on its site frames), train plus export is
timed, and the int8 file is scored too. Prints the table (mean and spread over seeds) and writes
OUT/curve.json and OUT/curve.md.
"""

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from navseg_keras.lite.cli import printed_from_kept_data
from navseg_keras.lite.core.machine import machine_line
from navseg_keras.lite.core.provenance import content_key, load_current, save_keyed


def site_folder(chosen, split, root, ground_ids, void_ids):
    """The chosen frames of ``split`` (by stem) with their own masks, as navseg-adapt import writes them."""
    masks = {Path(image).stem: (image, mask) for image, mask in split.pairs}
    for sub in ("images", "masks"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    for stem in chosen:
        image, mask = masks[stem]
        for source, sub in ((image, "images"), (mask, "masks")):
            target = root / sub / Path(source).name
            if not target.exists():
                os.symlink(Path(source).resolve(), target)
    (root / "labels.json").write_text(json.dumps({"ground_ids": ground_ids, "void_ids": void_ids}))


# The recipe of the first cells (batch 8, nothing frozen): their folders carry no recipe tag.
FIRST_RECIPE = {"epochs": 8, "steps_per_epoch": 20, "learning_rate": 5e-4, "batch_size": 8, "freeze": []}


def _recipe_note(row, default):
    """`` (batch_size 4)`` for a cell whose recipe differs from ``default``, else ``""``."""
    changed = {k: v for k, v in row.get("recipe", default).items() if default.get(k) != v}
    return f" ({', '.join(f'{k} {v}' for k, v in sorted(changed.items()))})" if changed else ""


def score(model, spec, ground_ids, void_ids, threads):
    from navseg_keras.lite.core.datasets import find_split, validate_split
    from navseg_keras.lite.scoring.scores import evaluate_predictor
    from navseg_keras.model_files import load_predictor

    split = find_split(spec, "val", ground_ids, void_ids)
    validate_split(split)
    return evaluate_predictor(load_predictor(model, threads, announce=False), split)["scores"]["ground_iou"]


def render(curve):
    """The table of ``curve`` (a run's curve.json): mean and spread over seeds per strategy, count and recipe."""
    parent, recipe = curve["parent"], curve["recipe"]
    selector = curve.get("selector")
    selector_note = (f"; its int8 file {selector}: {parent['selector_ground_iou']:.4f}"
                     if selector and "selector_ground_iou" in parent else "")
    lines = [f"Parent `{curve['parent_file']}` on `{curve['domain']}` val: ground IoU {parent['ground_iou']:.4f} "
             f"(fp32 .keras, label resolution){selector_note}.", "", "| strategy | frames | seeds | ground IoU mean | "
             "spread (min-max) | int8 mean | int8 spread | train + export (s) |", "|---|---|---|---|---|---|---|---|"]
    summary = {}
    for row in curve["cells"]:
        summary.setdefault((row["strategy"], row["count"], _recipe_note(row, recipe)), []).append(row)
    for (strategy, count, note), rows in summary.items():
        values = [r["ground_iou"] for r in rows]
        int8 = [r["ground_iou_int8"] for r in rows if "ground_iou_int8" in r]
        seconds = [r["train_and_export_seconds"] for r in rows if "train_and_export_seconds" in r]
        int8_cells = f"{np.mean(int8):.4f} | {min(int8):.4f}-{max(int8):.4f}" if int8 else "- | -"
        lines.append(f"| {strategy}{note} | {count} | {len(values)} | {np.mean(values):.4f} | "
                     f"{min(values):.4f}-{max(values):.4f} | {int8_cells} | "
                     f"{f'{np.mean(seconds):.0f}' if seconds else '-'} |")
    lines += ["", f"Recipe: {recipe} unless a row names a change."]
    return "\n".join(lines) + "\n"


def publish(curve, target):
    """``DOC#NAME``: the table into DOC's generated block NAME, its data to docs/reports/data/NAME.json."""
    from navseg_keras.lite.core.outputs import OutputError, publish_block

    try:
        kept = publish_block(target, render(curve), curve)
    except OutputError as error:
        raise SystemExit(str(error)) from None
    print(f"wrote the block {target.partition('#')[2]} of {target.partition('#')[0]} and {kept}")


def parse_recipe(text, parser, shipped):
    """``epochs=8,learning_rate=0.001`` as the changes it makes to the shipped recipe; unknown keys refused."""
    # freeze takes layer prefixes joined by "+" (the items are comma-separated): freeze=initial+stage2
    recipe = {key: (float(value) if key == "learning_rate" else value.split("+") if key == "freeze" else int(value))
              for key, value in (item.split("=") for item in text.split(",") if item)}
    unknown = set(recipe) - set(shipped)
    if unknown:
        parser.error(f"--recipe: unknown keys {sorted(unknown)}; known: {sorted(shipped)}")
    return recipe


def recipe_tag(full):
    """A cell folder's suffix: how its recipe differs from the first measured one (FIRST_RECIPE), so the
    folders of earlier cells keep their meaning when the shipped RECIPE changes."""
    return "".join(f"_{key}{'+'.join(value) if isinstance(value, list) else value}"
                   for key, value in sorted(full.items()) if FIRST_RECIPE.get(key) != value)


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is run
        return
    from navseg_keras.lite.core.datasets import find_split
    from navseg_keras.lite.labelling.selection import candidate_frames, select
    from navseg_keras.lite.labelling.selection import score as score_candidates
    from navseg_keras.model_files import load_predictor
    from navseg_keras.training.site_finetune import RECIPE, adapt

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parent", required=True, help="the .keras model adapted")
    parser.add_argument("--selector", help="the model select runs (default: the parent)")
    parser.add_argument("--domain", required=True, help="dataset spec of the new place (train: the pool, val: the score)")
    parser.add_argument("--ground-ids", default="1")
    parser.add_argument("--void-ids", default="")
    parser.add_argument("--counts", default="10")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--strategies", default="even")
    parser.add_argument("--recipe", action="append",
                        help="changes to the adaptation recipe, e.g. epochs=4,batch_size=4 (default: the shipped "
                             "RECIPE); cells of another recipe are kept apart; given again, each recipe is run in turn")
    parser.add_argument("--export", action="store_true",
                        help="also export each adapted model to int8 (navseg-adapt export, calibrated on its site "
                             "frames), time train plus export, and score the int8 file (the number a board sees)")
    parser.add_argument("--report-only", action="store_true",
                        help="table every finished cell under --out (any strategy, count, seed, recipe); run none")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", default="runs/adapt_curve")
    parser.add_argument("--publish", metavar="DOC#NAME",
                        help="also write the table into DOC's block <!-- generated: NAME --> and the curve to "
                             "docs/reports/data/NAME.json (--render-from JSON prints it again, measuring nothing)")
    args = parser.parse_args()
    ground_ids = [int(v) for v in args.ground_ids.split(",") if v]
    void_ids = [int(v) for v in args.void_ids.split(",") if v]
    recipes = [parse_recipe(text, parser, RECIPE) for text in (args.recipe or [""])]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pool = find_split(args.domain, "train", ground_ids, void_ids)
    images_dir = Path(pool.pairs[0][0]).parent
    candidates = None
    if not args.report_only:
        selector = load_predictor(args.selector or args.parent, args.threads, announce=False)
        candidates = score_candidates(candidate_frames(images_dir), selector)
    parent_file = out / "parent.json"
    # keyed by the files' contents: a new parent or selector under the same name is scored again
    parent_key = content_key([args.parent] + ([args.selector] if args.selector else []), domain=args.domain,
                             ground_ids=ground_ids, void_ids=void_ids)
    parent_scores = load_current(parent_file, parent_key)
    if parent_scores is None:
        parent_scores = {"ground_iou": score(args.parent, args.domain, ground_ids, void_ids, args.threads)}
        if args.selector and args.selector.endswith(".tflite"):
            parent_scores["selector_ground_iou"] = score(args.selector, args.domain, ground_ids, void_ids,
                                                         args.threads)
        save_keyed(parent_file, parent_key, parent_scores)
    parent_iou = parent_scores["ground_iou"]
    selector_note = (f"; its int8 file {args.selector}: {parent_scores['selector_ground_iou']:.4f}"
                     if "selector_ground_iou" in parent_scores else "")
    print(f"parent {args.parent} on {args.domain} val: ground IoU {parent_iou:.4f}{selector_note}", flush=True)
    results = []
    if args.report_only:
        results = [json.loads(path.read_text())["result"] for path in sorted(out.glob("*/result.json"))]
        results.sort(key=lambda r: (_recipe_note(r, RECIPE), r["strategy"], r["count"], r["seed"]))
    cells = [(recipe, strategy, int(count), int(seed)) for recipe in recipes for strategy in args.strategies.split(",")
             for count in args.counts.split(",") for seed in args.seeds.split(",")]
    for recipe, strategy, count, seed in ([] if args.report_only else cells):
        cell = out / f"{strategy}_{count}_{seed}{recipe_tag({**RECIPE, **recipe})}"
        result = cell / "result.json"
        key = content_key([args.parent], domain=args.domain, strategy=strategy, count=count, seed=seed,
                          recipe={**RECIPE, **recipe}, export=bool(args.export))
        row = load_current(result, key)
        if row is None:
            started = time.perf_counter()
            chosen = [c.name for c in select(candidates, count, strategy, seed)]
            site_folder(chosen, pool, cell / "site", ground_ids, void_ids)
            adapt(cell / "site", args.parent, cell / "adapted", holdout=0, seed=seed, threads=args.threads,
                  recipe=recipe)
            trained = time.perf_counter() - started
            extra = {}
            if args.export:
                from navseg_keras.adapt import main as adapt_command

                if adapt_command(["export", "--run", str(cell / "adapted"), "--quant", "int8"]) != 0:
                    raise SystemExit(f"navseg-adapt export failed for {cell}")
                int8 = cell / "adapted" / "export" / "adapted_int8.tflite"
                extra = {"train_and_export_seconds": round(time.perf_counter() - started, 1),
                         "ground_iou_int8": score(int8, args.domain, ground_ids, void_ids, args.threads)}
            iou = score(cell / "adapted" / "adapted.keras", args.domain, ground_ids, void_ids, args.threads)
            row = {"strategy": strategy, "count": count, "seed": seed, "frames": chosen,
                   "recipe": {**RECIPE, **recipe}, "ground_iou": iou, **extra,
                   "train_seconds": round(trained, 1), "seconds": round(time.perf_counter() - started, 1)}
            save_keyed(result, key, row)
        results.append(row)
        int8 = f", int8 {row['ground_iou_int8']:.4f}" if "ground_iou_int8" in row else ""
        timing = (f"train + export {row['train_and_export_seconds']} s" if "train_and_export_seconds" in row
                  else f"train {row.get('train_seconds', '?')} s")
        print(f"{strategy:<18} {count:>3} frames, seed {seed}: ground IoU {row['ground_iou']:.4f}{int8} "
              f"({timing}; {row['seconds']} s in all)", flush=True)
    curve = {"parent_file": args.parent, "selector": args.selector, "domain": args.domain, "recipe": RECIPE,
             "machine": machine_line(), "parent": parent_scores, "cells": results}
    (out / "curve.json").write_text(json.dumps(curve, indent=2))
    (out / "curve.md").write_text(render(curve))
    print(render(curve), end="")
    if args.publish:
        publish(curve, args.publish)


if __name__ == "__main__":
    main()
