"""The paper's Table 2 for a model on a dataset split.

``python -m navseg_keras.evaluate --model M.keras|M.tflite --data camvid:PATH --split val
[--resolution label|input] [--out DIR] [--save-overlays DIR]`` writes ``report.md`` and
``report.json``: recall, precision, accuracy (ground is the positive class), ground IoU, mean
IoU, and the per-image ground IoU distribution, void pixels excluded. Scores are computed at
each label's own resolution (``--resolution input``: at the model's input size). A ``.tflite``
model runs on LiteRT without TensorFlow.
"""

import argparse
import json
from pathlib import Path

from navseg_keras.lite.cli import UserError, add_backend_flag, add_threads_flag, check_threads, run_main
from navseg_keras.lite.evaluation import RESOLUTIONS, evaluate_predictor
from navseg_keras.predictors import load_predictor


def evaluate_path(model_path, spec, split_name, resolution="label", overlays_dir=None, skip_bad=False,
                  ground_ids=None, void_ids=None, fp16=False, threads=2, backend="litert"):
    """Evaluates a ``.keras`` or ``.tflite`` file on ``spec``'s split; returns the report."""
    from navseg_keras.lite.datasets import find_split, validate_split

    predictor = load_predictor(model_path, threads, fp16, backend)
    split = validate_split(find_split(spec, split_name, ground_ids, void_ids), skip_bad=skip_bad,
                           skip_hint="--skip-bad")
    report = evaluate_predictor(predictor, split, resolution, overlays_dir)
    report.update({"model": str(model_path), "data": spec, "split": split_name,
                   "skipped_pairs": len(split.skipped), "fp16_arithmetic": bool(fp16),
                   "runtime": predictor.kind})
    return report


def format_markdown(report):
    s = report["scores"]
    d = report["per_image_ground_iou"]
    return "\n".join([
        f"# Evaluation of {report['model']}" + (" (run with fp16 arithmetic)" if report.get("fp16_arithmetic") else ""),
        "",
        f"Data: `{report['data']}`, split `{report['split']}`, {report['images']} images "
        f"({report['skipped_pairs']} skipped); scored at {report['resolution']}.", "",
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
    parser.add_argument("--resolution", default="label", choices=tuple(RESOLUTIONS),
                        help="score at each label's own resolution (default) or at the model's input size")
    parser.add_argument("--out", help="folder for report.md and report.json (default: beside the model)")
    parser.add_argument("--save-overlays", metavar="DIR", help="write coloured overlays of every image here")
    parser.add_argument("--skip-bad", action="store_true", help="skip bad image/mask pairs instead of stopping")
    parser.add_argument("--fp16", action="store_true", help="run the .tflite file with fp16 arithmetic (XNNPACK)")
    add_threads_flag(parser)
    add_backend_flag(parser)
    args = parser.parse_args(argv)
    check_threads(args.threads)
    out = Path(args.out) if args.out else Path(args.model).parent / f"eval_{Path(args.model).stem}_{args.split}"
    report = evaluate_path(args.model, args.data, args.split, args.resolution, args.save_overlays, args.skip_bad,
                           fp16=args.fp16, threads=args.threads, backend=args.backend)
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "report.json").write_text(json.dumps(report, indent=2))
        (out / "report.md").write_text(format_markdown(report))
    except OSError as error:
        raise UserError(f"cannot write the report to {out} ({error.strerror}); choose another --out") from None
    print(format_markdown(report))
    print(f"wrote {out / 'report.md'} and {out / 'report.json'}")
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
