"""The paper's Table 2 for a model on a dataset split.

``python -m navseg_keras.evaluate --model M.keras|M.tflite --data camvid:PATH --split val
[--out DIR] [--save-overlays DIR]`` writes ``report.md`` and ``report.json``: recall, precision,
accuracy (ground is the positive class), ground IoU, mean IoU, and the per-image ground IoU
distribution. Scores are computed at the model's input size, void pixels excluded.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from navseg_keras.cli import UserError, run_main
from navseg_keras.metrics import confusion_matrix, scores


def _per_image_iou(labels, predicted):
    cm = confusion_matrix(labels, predicted)
    union = cm[1].sum() + cm[:, 1].sum() - cm[1, 1]
    return float(cm[1, 1] / union) if union else 1.0


def summarize(cm, per_image):
    per_image = np.asarray(per_image)
    return {
        "scores": {k: round(float(v), 6) for k, v in scores(cm).items()},
        "confusion_matrix": np.asarray(cm).tolist(),
        "images": int(per_image.size),
        "per_image_ground_iou": {
            "mean": round(float(per_image.mean()), 6), "min": round(float(per_image.min()), 6),
            "p10": round(float(np.percentile(per_image, 10)), 6),
            "median": round(float(np.median(per_image)), 6),
            "p90": round(float(np.percentile(per_image, 90)), 6),
        },
    }


def _accumulate(batches, predict, overlays_dir=None):
    """Runs ``predict`` over ``(images float [0,1], labels)`` batches; returns the summary."""
    cm = np.zeros((2, 2), np.int64)
    per_image = []
    index = 0
    for images, labels in batches:
        images, labels = np.asarray(images), np.asarray(labels)
        predicted = predict(images)
        for i in range(len(images)):
            cm += confusion_matrix(labels[i], predicted[i])
            per_image.append(_per_image_iou(labels[i], predicted[i]))
            if overlays_dir is not None:
                from navseg_keras.viz import save_overlay

                save_overlay(Path(overlays_dir) / f"{index:05d}.png", images[i], predicted[i], labels[i])
            index += 1
    return summarize(cm, per_image)


def evaluate_keras(model, split, batch_size=8, overlays_dir=None):
    """Table 2 scores of a Keras model on a validated split, at the model's input size."""
    from navseg_keras._backend import tf
    from navseg_keras.data.pipeline import eval_dataset

    size = tuple(model.input_shape[1:3])
    predict_fn = tf.function(lambda x: tf.argmax(model(x, training=False), axis=-1))
    return _accumulate(eval_dataset(split, size, batch_size, cache=False).as_numpy_iterator(),
                       lambda images: predict_fn(images).numpy(), overlays_dir)


def evaluate_tflite(model_path, split, overlays_dir=None, num_threads=2, fp16=False):
    """Table 2 scores of a ``.tflite`` model (run with LiteRT; ``fp16``: with fp16 arithmetic)."""
    from navseg_keras.data.pipeline import eval_dataset
    from navseg_keras.runtime import SegmentationRuntime

    runtime = SegmentationRuntime(model_path, num_threads=num_threads, fp16=fp16)
    return _accumulate(eval_dataset(split, runtime.input_size, 1, cache=False).as_numpy_iterator(),
                       lambda images: runtime.predict_labels_float(images), overlays_dir)


def evaluate_path(model_path, spec, split_name, batch_size=8, overlays_dir=None, skip_bad=False,
                  ground_ids=None, void_ids=None, fp16=False):
    """Evaluates a ``.keras`` or ``.tflite`` file on ``spec``'s split; returns the report."""
    from navseg_keras.data.sources import find_split, validate_split

    if fp16 and Path(model_path).suffix != ".tflite":
        raise UserError(f"--fp16 runs a .tflite file with fp16 arithmetic; {model_path} is not one")
    split = validate_split(find_split(spec, split_name, ground_ids, void_ids), skip_bad=skip_bad)
    path = Path(model_path)
    if path.suffix == ".tflite":
        report = evaluate_tflite(path, split, overlays_dir, fp16=fp16)
    else:
        from navseg_keras.io import load_keras_model

        report = evaluate_keras(load_keras_model(path, compile=False), split, batch_size, overlays_dir)
    report.update({"model": str(path), "data": spec, "split": split_name,
                   "skipped_pairs": len(split.skipped), "fp16_arithmetic": bool(fp16)})
    return report


def format_markdown(report):
    s = report["scores"]
    d = report["per_image_ground_iou"]
    return "\n".join([
        f"# Evaluation of {report['model']}" + (" (run with fp16 arithmetic)" if report.get("fp16_arithmetic") else ""),
        "",
        f"Data: `{report['data']}`, split `{report['split']}`, {report['images']} images "
        f"({report['skipped_pairs']} skipped).", "",
        "| recall | precision | accuracy | ground IoU | mean IoU | F1 |",
        "|---|---|---|---|---|---|",
        f"| {s['recall']:.4f} | {s['precision']:.4f} | {s['accuracy']:.4f} | {s['ground_iou']:.4f} | "
        f"{s['mean_iou']:.4f} | {s['f1']:.4f} |", "",
        "Per-image ground IoU: "
        f"mean {d['mean']:.4f}, min {d['min']:.4f}, p10 {d['p10']:.4f}, median {d['median']:.4f}, p90 {d['p90']:.4f}.",
        "",
    ])


def _main(argv):
    parser = argparse.ArgumentParser(prog="python -m navseg_keras.evaluate", description=__doc__.splitlines()[0])
    parser.add_argument("--model", required=True, help=".keras or .tflite file")
    parser.add_argument("--data", required=True, help="dataset spec KIND:PATH, e.g. camvid:../shared/datasets/camvid")
    parser.add_argument("--split", default="val")
    parser.add_argument("--out", help="folder for report.md and report.json (default: beside the model)")
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--save-overlays", metavar="DIR", help="write coloured overlays of every image here")
    parser.add_argument("--skip-bad", action="store_true", help="skip bad image/mask pairs instead of stopping")
    parser.add_argument("--fp16", action="store_true", help="run the .tflite file with fp16 arithmetic (XNNPACK)")
    args = parser.parse_args(argv)
    report = evaluate_path(args.model, args.data, args.split, args.batch_size, args.save_overlays, args.skip_bad,
                           fp16=args.fp16)
    out = Path(args.out) if args.out else Path(args.model).parent / f"eval_{Path(args.model).stem}_{args.split}"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UserError(f"cannot create {out}: {error.strerror}") from None
    (out / "report.json").write_text(json.dumps(report, indent=2))
    (out / "report.md").write_text(format_markdown(report))
    print(format_markdown(report))
    print(f"wrote {out / 'report.md'} and {out / 'report.json'}")
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
