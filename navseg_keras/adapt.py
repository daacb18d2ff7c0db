"""Site adaptation, stage by stage: pick the frames worth labelling, bring the labels back.

``python -m navseg_keras.adapt select --source VIDEO_OR_DIR --model M --count K --out DIR``
    picks K frames of a site video or image folder (navseg_keras.lite.selection: spread over
    time and appearance, weighted to where the model is unsure) and writes them to DIR/images/
    with the model's masks as pre-labels, polygons labelled ``ground`` and ``not_ground``, in
    three formats: LabelMe (a JSON beside each image), CVAT "images 1.1" (DIR/cvat_annotations.xml)
    and COCO (DIR/coco.json). Correct them in the tool of your choice.
``python -m navseg_keras.adapt import --labels FILE_OR_DIR --ground NAMES [--void NAMES] --out DIR``
    reads the corrected labels back (LabelMe JSONs, a CVAT XML or a COCO JSON) into the folder
    layout (DIR/images, DIR/masks with 1 ground, 0 not ground, 255 void, DIR/labels.json), which
    ``--set data.dataset=folder:DIR`` trains on.

Both stages run without TensorFlow (the base install).
"""

import json
import shutil
import sys
from pathlib import Path

import cv2
import numpy as np

from navseg_keras.lite.annotations import (
    LabelNames,
    mask_from_shapes,
    mask_to_shapes,
    read_labels,
    write_coco,
    write_cvat,
    write_labelme,
)
from navseg_keras.lite.cli import ArgumentParser, UserError, add_threads_flag, check_threads, run_main
from navseg_keras.lite.outputs import check_output_dir
from navseg_keras.lite.selection import MAX_CANDIDATES, STRATEGIES, candidate_frames, score, select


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
    from navseg_keras.predictors import load_predictor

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
    (out / "selection.json").write_text(json.dumps(record, indent=2))
    picked = float(np.mean([c.uncertainty for c in chosen]))
    print(f"selected {len(chosen)} of {len(candidates)} candidate frames ({args.strategy}); mean uncertainty "
          f"{picked:.4f} against {everyone:.4f} for all candidates")
    print(f"wrote {images}/ (frames and LabelMe pre-labels), {out / 'cvat_annotations.xml'}, {out / 'coco.json'}")
    print(f"correct the masks, then: python -m navseg_keras.adapt import --labels {images} --ground ground --out DIR")
    return 0


def run_import(args):
    names = LabelNames(tuple(args.ground.split(",")), tuple(args.not_ground.split(",")),
                       tuple(args.void.split(",")) if args.void else ())
    labelled = read_labels(args.labels, args.images)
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
    (out / "labels.json").write_text(json.dumps({"ground_ids": [1], "void_ids": [255]}))
    pixels = np.concatenate([m.reshape(-1) for m in masks])
    print(f"imported {len(labelled)} labelled frames into {out}: ground {np.mean(pixels == 1):.1%}, "
          f"not ground {np.mean(pixels == 0):.1%}, void {np.mean(pixels == 255):.1%} of the pixels")
    print(f"train on them with --set data.dataset=folder:{out}")
    return 0


def _main(argv):
    parser = ArgumentParser(prog="python -m navseg_keras.adapt", description=__doc__.splitlines()[0])
    stages = parser.add_subparsers(dest="stage", required=True)
    chooser = stages.add_parser("select", help="pick the frames worth labelling, with pre-labels")
    chooser.add_argument("--source", required=True, help="a site video or image folder")
    chooser.add_argument("--model", required=True, help="the current model (.tflite or .keras)")
    chooser.add_argument("--count", type=int, default=10, help="frames to label (default 10)")
    chooser.add_argument("--out", required=True, help="folder for the frames and the labelling tasks")
    chooser.add_argument("--strategy", default="diverse_uncertain", choices=STRATEGIES)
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
    reader.add_argument("--images", help="where the images are, if not beside the label files or in images/")
    reader.add_argument("--out", required=True, help="folder for images/, masks/ and labels.json")
    args = parser.parse_args(argv)
    return run_select(args) if args.stage == "select" else run_import(args)


def main(argv=None) -> int:
    return run_main(_main, sys.argv[1:] if argv is None else argv)


if __name__ == "__main__":
    raise SystemExit(main())
