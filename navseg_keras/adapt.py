"""Site adaptation, stage by stage: pick the frames worth labelling, bring the labels back.

``python -m navseg_keras.adapt select --source VIDEO_OR_DIR --model M --count K --out DIR``
    picks K frames of a site video or image folder (navseg_keras.lite.labelling.selection: spread over
    time and appearance, weighted to where the model is unsure) and writes them to DIR/images/
    with the model's masks as pre-labels, polygons labelled ``ground`` and ``not_ground``, in
    three formats: LabelMe (a JSON beside each image), CVAT "images 1.1" (DIR/cvat_annotations.xml)
    and COCO (DIR/coco.json). Correct them in the tool of your choice.
``python -m navseg_keras.adapt import --labels FILE_OR_DIR --ground NAMES [--void NAMES] --out DIR``
    reads the corrected labels back (LabelMe JSONs, a CVAT XML or a COCO JSON) into the folder
    layout (DIR/images, DIR/masks with 1 ground, 0 not ground, 255 void, DIR/labels.json), which
    ``--set data.dataset=folder:DIR`` trains on.
``python -m navseg_keras.adapt train --data DIR --model M.keras --out RUN``
    fine-tunes the parent model on those frames at its own input size
    (navseg_keras.training.site_finetune: a share held back scores it before and after), and writes
    RUN/adapted.keras, RUN/adapt_report.md and overlays of the frames that changed most.
``python -m navseg_keras.adapt self --source VIDEO_OR_DIR --model M.keras --out RUN [--teacher T ...]``
    without labels: the teachers' (default: the parent's) confident pixels on the site's frames,
    mirrored and averaged, train the parent (navseg_keras.lite.labelling.pseudolabels); the result is kept
    only if it stays sane beside its parent on those frames, and otherwise set aside as refused.
``python -m navseg_keras.adapt export --run RUN``
    writes RUN/export/adapted_fp32.tflite and adapted_int8.tflite, calibrated on the site's frames
    and verified against the adapted model, with a card RUN/export/adapted.md.

``python -m navseg_keras.adapt run --source VIDEO_OR_DIR --model M.keras --out DIR``
    all four in DIR/select, DIR/data and DIR/train, with a pause for labelling: it stops after
    select (or waits at a terminal) until the labels are corrected, and each rerun of the same
    command goes on from the first stage not yet done.

select and import run without TensorFlow (the base install); train, export and run need the
[train] extra.
"""

import argparse
import json
import shutil
import sys
from pathlib import Path

import cv2
import numpy as np

from navseg_keras.lite.cli import (
    ArgumentParser,
    UserError,
    add_recipe_flags,
    add_threads_flag,
    check_threads,
    load_recipe,
    run_main,
)
from navseg_keras.lite.core.outputs import check_output_dir, write_text_atomic
from navseg_keras.lite.labelling.annotations import (
    LabelNames,
    mask_from_shapes,
    mask_to_shapes,
    read_labels,
    write_coco,
    write_cvat,
    write_labelme,
)
from navseg_keras.lite.labelling.pseudolabels import DEFAULT_FRAMES, DEFAULT_THRESHOLD
from navseg_keras.lite.labelling.selection import (
    DEFAULT_STRATEGY,
    MAX_CANDIDATES,
    STRATEGIES,
    candidate_frames,
    score,
    select,
)
from navseg_keras.lite.recipe import ExportConfig


def _empty_out(out, option="--out"):
    """``out`` made, or refused when it holds an earlier run's frames (the two would mix)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UserError(f"{option} {out}: is a file; give a folder")
    for sub in ("images", "masks"):
        if (out / sub).is_dir() and any((out / sub).iterdir()):
            raise UserError(f"{option} {out}: {sub}/ holds an earlier run's files; empty it or choose another folder")
    out.mkdir(parents=True, exist_ok=True)
    check_output_dir(out, option)
    return out


def run_select(args):
    from navseg_keras.model_files import load_predictor

    if args.count < 1:
        raise UserError(f"--count {args.count}: give at least 1 frame to label")
    if args.candidates < args.count:
        raise UserError(f"--candidates {args.candidates}: give at least --count ({args.count})")
    threads = check_threads(args.threads)
    out = _empty_out(args.out)
    predictor = load_predictor(args.model, threads, announce=False)
    candidates = score(candidate_frames(args.source, args.candidates), predictor)
    chosen = select(candidates, args.count, args.strategy, args.seed)
    images = out / "images"
    images.mkdir(exist_ok=True)
    tasks = []
    for candidate in chosen:
        name = f"{candidate.name}.png"
        if not cv2.imwrite(str(images / name), candidate.image):
            raise UserError(f"--out {out}: cannot write {images / name}")
        mask = (candidate.probability > 0.5).astype(np.uint8)
        shapes = mask_to_shapes(mask)
        height, width = mask.shape
        write_labelme(images / f"{candidate.name}.json", name, shapes, height, width)
        tasks.append((name, height, width, shapes))
    write_cvat(out / "cvat_annotations.xml", tasks)
    write_coco(out / "coco.json", tasks)
    everyone = float(np.mean([c.uncertainty for c in candidates]))
    record = {"source": str(args.source), "model": str(args.model), "strategy": args.strategy, "seed": args.seed,
              "candidates": len(candidates), "mean_uncertainty_all": round(everyone, 5),
              "frames": [{"name": c.name, "position": round(float(c.position), 5),
                          "uncertainty": round(c.uncertainty, 5)} for c in chosen]}
    write_text_atomic(out / "selection.json", json.dumps(record, indent=2))
    picked = float(np.mean([c.uncertainty for c in chosen]))
    print(f"selected {len(chosen)} of {len(candidates)} candidate frames ({args.strategy}); mean uncertainty "
          f"{picked:.4f} against {everyone:.4f} for all candidates")
    print(f"wrote {images}/ (frames and LabelMe pre-labels), {out / 'cvat_annotations.xml'}, {out / 'coco.json'}")
    if getattr(args, "hint", True):
        print(f"correct the masks, then: python -m navseg_keras.adapt import --labels {images} --ground ground --out DIR")
    return 0


def run_import(args):
    names = LabelNames(tuple(args.ground.split(",")), tuple(args.not_ground.split(",")),
                       tuple(args.void.split(",")) if args.void else ())
    labelled = read_labels(args.labels, args.image_dir)
    if not labelled:
        raise UserError(f"--labels {args.labels}: holds no labelled images")
    stems = {}
    for item in labelled:
        if item.image.stem in stems:
            raise UserError(f"{item.source}: {item.image.name} and {stems[item.image.stem]} share the stem "
                            f"{item.image.stem!r}; the folder layout pairs images and masks by stem: rename one")
        stems[item.image.stem] = item.image
    masks = [mask_from_shapes(item, names) for item in labelled]  # every file checked before anything is written
    out = _empty_out(args.out)
    (out / "images").mkdir(exist_ok=True)
    (out / "masks").mkdir(exist_ok=True)
    for item, mask in zip(labelled, masks, strict=True):
        shutil.copyfile(item.image, out / "images" / item.image.name)
        if not cv2.imwrite(str(out / "masks" / f"{item.image.stem}.png"), mask):
            raise UserError(f"--out {out}: cannot write a mask there")
    write_text_atomic(out / "labels.json", json.dumps({"ground_ids": [1], "void_ids": [255]}))
    pixels = np.concatenate([m.reshape(-1) for m in masks])
    print(f"imported {len(labelled)} labelled frames into {out}: ground {np.mean(pixels == 1):.1%}, "
          f"not ground {np.mean(pixels == 0):.1%}, void {np.mean(pixels == 255):.1%} of the pixels")
    print(f"train on them with --set data.dataset=folder:{out}")
    return 0


def run_train(args):
    from navseg_keras.training.site_finetune import RECIPE, adapt

    threads = check_threads(args.threads)
    recipe = {key: value for key, value in (("epochs", args.epochs), ("steps_per_epoch", args.steps),
                                            ("learning_rate", args.learning_rate)) if value is not None}
    for key, value in recipe.items():
        if not value > 0:
            raise UserError(f"--{key.replace('_per_epoch', '').replace('_', '-')} {value}: give a number above 0")
    report = adapt(args.data, args.model, args.out, args.holdout, args.seed, recipe, threads, load_recipe(args))
    print(f"adapted {args.model} on {len(report['trained_on'])} frames ({RECIPE | recipe}): {args.out}/adapted.keras")
    if "ground_iou_before" in report:
        print(f"ground IoU on {len(report['held_back'])} held-back frames: {report['ground_iou_before']:.4f} before, "
              f"{report['ground_iou_after']:.4f} after (per frame and overlays: {args.out}/adapt_report.md, "
              f"{args.out}/overlays/)")
    print(f"export it for the board: python -m navseg_keras.adapt export --run {args.out}")
    return 0


GUARD_FRAMES = 60  # site frames the guard compares student and parent on


def run_self(args):
    """Label-free adaptation: the teachers' confident pixels on the site's frames, a fine-tuning of the
    parent on them, and the guard; the parent is never overwritten, a refused model is set aside."""
    import os

    from navseg_keras.lite.labelling.pseudolabels import guard, write_pseudo_labels
    from navseg_keras.lite.labelling.selection import candidate_frames
    from navseg_keras.model_files import load_predictor
    from navseg_keras.training.site_finetune import adapt

    threads = check_threads(args.threads)
    parent, out = Path(args.model), Path(args.out)
    if parent.suffix != ".keras" or not parent.is_file():
        raise UserError(f"--model {parent}: give the parent's .keras file (the .tflite files are its exports)")
    if (out / "adapted.keras").resolve() == parent.resolve():
        raise UserError(f"--out {out}: would overwrite the parent {parent}; choose another folder")
    teachers = [load_predictor(path, threads, announce=False) for path in (args.teacher or [parent])]
    labelled = write_pseudo_labels(args.source, teachers, out / "pseudo", args.frames, args.threshold)
    print(f"pseudo-labelled {labelled.frames} frames: {labelled.kept_share:.1%} of the pixels kept "
          f"(teacher at least {args.threshold} sure), {labelled.ground_share:.1%} of them ground", flush=True)
    recipe = {key: value for key, value in (("epochs", args.epochs), ("steps_per_epoch", args.steps)) if value}
    report = adapt(out / "pseudo", parent, out, 0.0, args.seed, recipe, threads, load_recipe(args))
    frames = [cv2.cvtColor(c.image, cv2.COLOR_BGR2RGB) for c in candidate_frames(args.source, GUARD_FRAMES)]
    verdict, facts = guard(load_predictor(parent, threads, announce=False),
                           load_predictor(out / "adapted.keras", threads, announce=False), frames)
    report["label_free"] = {"source": str(args.source), "teachers": [str(t) for t in (args.teacher or [parent])],
                            "threshold": args.threshold, "frames": labelled.frames,
                            "kept_share": round(labelled.kept_share, 4), "guard": facts, "refused": verdict}
    write_text_atomic(out / "adapt_report.json", json.dumps(report, indent=2))
    print(f"guard on {len(frames)} site frames: ground share {facts['ground_share'][0]} -> {facts['ground_share'][1]}, "
          f"agreement with the parent {facts['agreement_with_parent']}, confidence {facts['confidence'][0]} -> "
          f"{facts['confidence'][1]}")
    if verdict is not None:
        os.replace(out / "adapted.keras", out / "refused.keras")
        raise UserError(f"the adapted model is refused: {verdict}; it is kept aside as {out / 'refused.keras'}, and "
                        f"the parent {parent} is unchanged")
    print(f"adapted without labels: {out / 'adapted.keras'}; export it: python -m navseg_keras.adapt export --run {out}")
    return 0


def run_export(args):
    from navseg_keras.export.exporter import export_model

    run = Path(args.run)
    report_path = run / "adapt_report.json"
    if not (run / "adapted.keras").is_file() or not report_path.is_file():
        raise UserError(f"--run {run}: holds no adapted.keras and adapt_report.json; run navseg-adapt train first")
    adapted = json.loads(report_path.read_text())
    frames = f"folder:{run / 'frames'}"
    quants = tuple(q.strip() for q in args.quant.split(",") if q.strip())
    if not quants:
        raise UserError("--quant: give at least one of fp32, int8")
    recipe = load_recipe(args)
    settings = recipe.export if recipe else ExportConfig()
    exported = export_model(run / "adapted.keras", run / "export", quants, calib_spec=frames, calib_n=settings.calib_n,
                            verify_spec=frames, verify_split="val", verify_n=settings.verify_n, io_type=settings.io_type)
    card = [f"# adapted: {adapted['parent']} fine-tuned on a site's frames", "",
            f"- Parent model: `{adapted['parent']}` (its card names its own training data and licence).",
            f"- Site frames: {adapted['frames']} labelled frames from `{adapted['data']}` at {adapted['input_size']}; "
            f"trained on {len(adapted['trained_on'])}, held back {len(adapted['held_back'])}.",
            f"- Recipe: {adapted['recipe']}, seed {adapted['seed']} (`navseg-adapt train`)."]
    if "ground_iou_before" in adapted:
        card.append(f"- Ground IoU on the held-back frames: {adapted['ground_iou_before']:.4f} before (the parent), "
                    f"{adapted['ground_iou_after']:.4f} after (the adapted `.keras`).")
    for quant, entry in exported["files"].items():
        card.append(f"- `{Path(entry['path']).name}`: {entry['size_kb']} KiB; agrees with the adapted `.keras` on "
                    f"{entry['pixel_agreement']:.4f} of the pixels of the site's "
                    f"{'held-back' if adapted['held_back'] else 'training'} frames"
                    + ("; int8 ranges calibrated on the site's training frames" if quant == "int8" else "") + ".")
    write_text_atomic(run / "export" / "adapted.md", "\n".join(card) + "\n")
    print(f"wrote {run / 'export'}/ ({', '.join(Path(e['path']).name for e in exported['files'].values())}) "
          f"and its card adapted.md")
    return 0


def run_all(args):
    """select, a pause for labelling, import, train and export, in ``--out``'s subfolders; a stage
    whose output is there is not run again, so the same command goes on where it stopped."""
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: is a file; give a folder")
    if Path(args.model).suffix != ".keras":
        raise UserError(f"--model {args.model}: run fine-tunes the parent, so it needs the .keras model "
                        "(--selector may name its .tflite export for select)")
    chosen, data, run = out / "select", out / "data", out / "train"
    if not (chosen / "selection.json").is_file():
        if chosen.exists():  # a select killed before its record: its frames are incomplete
            shutil.rmtree(chosen)
        run_select(argparse.Namespace(source=args.source, model=args.selector or args.model, count=args.count,
                                      candidates=args.candidates, strategy=args.strategy, seed=args.seed,
                                      threads=args.threads, out=chosen, hint=False))
    if not (data / "labels.json").is_file():
        labels = Path(args.labels) if args.labels else chosen / "images"
        if not args.labels and not _labelled(chosen, args.yes):
            print(f"label the frames, then run the same command again with --labels FILE_OR_DIR (a CVAT XML or "
                  f"COCO JSON you exported), or with --yes when the LabelMe files in {chosen / 'images'} are "
                  f"corrected in place", file=sys.stderr)
            return 0
        if data.exists():  # an import killed before labels.json
            shutil.rmtree(data)
        run_import(argparse.Namespace(labels=labels, image_dir=None if args.labels is None else chosen / "images",
                                      ground=args.ground, not_ground=args.not_ground, void=args.void, out=data))
    if not (run / "adapted.keras").is_file() or not (run / "adapt_report.json").is_file():
        run_train(argparse.Namespace(data=data, model=args.model, out=run, holdout=args.holdout, seed=args.seed,
                                     epochs=args.epochs, steps=args.steps, learning_rate=args.learning_rate,
                                     threads=args.threads, config=args.config, set=args.set))
    if not (run / "export" / "adapted.md").is_file():
        run_export(argparse.Namespace(run=run, quant=args.quant, config=args.config, set=args.set))
    print(f"adapted model for the board: {run / 'export'} (card adapted.md)")
    return 0


def _labelled(chosen, yes):
    """Whether the user says the pre-labels are corrected: --yes, or Enter at a terminal."""
    if yes:
        return True
    if not sys.stdin.isatty():
        return False
    print(f"correct the masks of {chosen / 'images'} in LabelMe (or load {chosen / 'cvat_annotations.xml'} or "
          f"{chosen / 'coco.json'} in CVAT and rerun with --labels), then press Enter here; Ctrl-C stops, and the "
          "same command goes on later", file=sys.stderr)
    input()
    return True


def _main(argv):
    parser = ArgumentParser(prog="navseg adapt", description=__doc__.splitlines()[0])
    stages = parser.add_subparsers(dest="stage", required=True)
    chooser = stages.add_parser("select", help="pick the frames worth labelling, with pre-labels")
    chooser.add_argument("--source", required=True, help="a site video or image folder")
    chooser.add_argument("--model", required=True, help="the current model (.tflite or .keras)")
    chooser.add_argument("--count", type=int, default=10, help="frames to label (default 10)")
    chooser.add_argument("--out", required=True, help="folder for the frames and the labelling tasks")
    chooser.add_argument("--strategy", default=DEFAULT_STRATEGY, choices=STRATEGIES, help="how the frames are chosen")
    chooser.add_argument("--candidates", type=int, default=MAX_CANDIDATES,
                         help=f"frames considered, evenly spaced over the source (default {MAX_CANDIDATES})")
    chooser.add_argument("--seed", type=int, default=0, help="for --strategy random")
    add_threads_flag(chooser)
    reader = stages.add_parser("import", help="read corrected labels back into the folder layout")
    reader.add_argument("--labels", required=True, help="LabelMe JSONs (a file or folder), a CVAT XML or a COCO JSON")
    reader.add_argument("--ground", required=True, help="comma-separated label names that mean ground")
    reader.add_argument("--not-ground", default="not_ground,background",
                        help="comma-separated label names that mean not ground (default: not_ground,background); "
                             "pixels no shape covers are not ground too")
    reader.add_argument("--void", default="", help="comma-separated label names left out of training and scores")
    reader.add_argument("--image-dir", help="where the images are, if not beside the label files or in images/")
    reader.add_argument("--out", required=True, help="folder for images/, masks/ and labels.json")
    trainer = stages.add_parser("train", help="fine-tune the model on the imported frames, scored before and after")
    trainer.add_argument("--data", required=True, help="the folder navseg-adapt import wrote")
    trainer.add_argument("--model", required=True, help="the parent .keras model, e.g. saved_models/navseg_general.keras")
    trainer.add_argument("--out", required=True, help="run folder: adapted.keras, adapt_report.md, overlays/")
    trainer.add_argument("--holdout", type=float, default=0.2,
                         help="share of the frames held back to score before and after (0: train on all)")
    trainer.add_argument("--epochs", type=int, help="default: the measured recipe's")
    trainer.add_argument("--steps", type=int, help="batches per epoch (default: the measured recipe's)")
    trainer.add_argument("--learning-rate", type=float, help="default: the measured recipe's")
    trainer.add_argument("--seed", type=int, default=0, help="the training seed")
    add_recipe_flags(trainer, "augmentation, class weights and optimizer settings (e.g. the parent's recipe)")
    add_threads_flag(trainer)
    learner = stages.add_parser("self", help="label-free: fine-tune on a teacher's confident pixels of the site's "
                                             "frames, kept only if it stays sane beside its parent")
    learner.add_argument("--source", required=True, help="a site video or image folder (no labels)")
    learner.add_argument("--model", required=True, help="the parent .keras model, e.g. saved_models/lraspp_general.keras")
    learner.add_argument("--out", required=True, help="run folder: pseudo/, adapted.keras, adapt_report.json")
    learner.add_argument("--teacher", action="extend", nargs="+", metavar="MODEL",
                         help="the teacher(s) whose averaged, mirrored predictions label the frames (.tflite or "
                              ".keras; default: the parent itself)")
    learner.add_argument("--frames", type=int, default=DEFAULT_FRAMES,
                         help=f"site frames, evenly spaced (default {DEFAULT_FRAMES})")
    learner.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD,
                         help=f"a pixel is labelled where the teacher is this sure (default {DEFAULT_THRESHOLD})")
    learner.add_argument("--epochs", type=int, help="default: the measured recipe's")
    learner.add_argument("--steps", type=int, help="batches per epoch (default: the measured recipe's)")
    learner.add_argument("--seed", type=int, default=0, help="the training seed")
    add_recipe_flags(learner, "augmentation, class weights and optimizer settings (e.g. the parent's recipe)")
    add_threads_flag(learner)
    exporter = stages.add_parser("export", help="fp32 and int8 .tflite of the adapted model, with a card")
    exporter.add_argument("--run", required=True, help="the folder navseg-adapt train wrote")
    exporter.add_argument("--quant", default="fp32,int8", help="comma-separated: fp32, fp16, int8")
    add_recipe_flags(exporter, "export section (calibration and verification frame counts, the int8 io type)")
    everything = stages.add_parser("run", help="all four stages, with a pause for labelling; rerun to go on")
    everything.add_argument("--source", required=True, help="a site video or image folder")
    everything.add_argument("--model", required=True, help="the parent .keras model, e.g. saved_models/navseg_general.keras")
    everything.add_argument("--selector", help="the model select scores frames with (default --model; its .tflite "
                                               "export is faster)")
    everything.add_argument("--out", required=True, help="folder for select/, data/ and train/")
    everything.add_argument("--count", type=int, default=10, help="frames to label (default 10)")
    everything.add_argument("--strategy", default=DEFAULT_STRATEGY, choices=STRATEGIES, help="as in select")
    everything.add_argument("--candidates", type=int, default=MAX_CANDIDATES, help="as in select")
    everything.add_argument("--labels", help="the corrected labels, if not the LabelMe files in OUT/select/images")
    everything.add_argument("--yes", action="store_true", help="the LabelMe files in OUT/select/images are corrected")
    everything.add_argument("--ground", default="ground", help="comma-separated label names that mean ground "
                                                              "(default: ground, as the pre-labels name it)")
    everything.add_argument("--not-ground", default="not_ground,background", help="as in import")
    everything.add_argument("--void", default="", help="as in import")
    everything.add_argument("--holdout", type=float, default=0.2, help="as in train")
    everything.add_argument("--epochs", type=int, help="as in train")
    everything.add_argument("--steps", type=int, help="as in train")
    everything.add_argument("--learning-rate", type=float, help="as in train")
    everything.add_argument("--seed", type=int, default=0, help="as in train")
    everything.add_argument("--quant", default="fp32,int8", help="as in export")
    add_recipe_flags(everything, "settings train and export read (as in train and export)")
    add_threads_flag(everything)
    args = parser.parse_args(argv)
    stage = {"select": run_select, "import": run_import, "train": run_train, "self": run_self, "export": run_export,
             "run": run_all}[args.stage]
    return stage(args)


def main(argv=None) -> int:
    return run_main(_main, sys.argv[1:] if argv is None else argv)


if __name__ == "__main__":
    raise SystemExit(main())
