"""The paper's Table 2 for a model on one or several dataset splits.

``python -m navseg_keras.evaluate --model M.keras|M.tflite --data camvid:PATH [--data folder:PATH ...]
[--datasets-from CONFIG | --config RECIPE] --split val [--resolution label|input] [--out DIR]``
writes ``report.md`` and ``report.json``: recall, precision, accuracy (ground is the positive
class), ground IoU, mean IoU, and the per-image ground IoU distribution, void pixels excluded.
Several datasets give one row each and their mean (every dataset counts once). ``--datasets-from``
takes the datasets, with their label groupings, from a recipe (``general_data``, a YAML path, or a run
folder's ``config.yaml``); ``--config RECIPE`` reads its ``eval:`` section too (datasets, split, resolution). Scores are computed at each label's own resolution
(``--resolution input``: at the model's input size). A ``.tflite`` model runs on LiteRT without
TensorFlow.
"""

import json
from pathlib import Path

import numpy as np

from navseg_keras.lite.cli import (
    ArgumentParser,
    UserError,
    add_backend_flag,
    add_recipe_flags,
    add_threads_flag,
    check_threads,
    load_recipe,
    run_main,
)
from navseg_keras.lite.core.datasets import dataset_specs
from navseg_keras.lite.core.outputs import check_output_dir, write_text_atomic
from navseg_keras.lite.recipe import EvalConfig, data_specs
from navseg_keras.lite.scoring.scores import RESOLUTIONS, evaluate_predictor
from navseg_keras.model_files import load_predictor

SCORE_COLUMNS = ("recall", "precision", "accuracy", "ground_iou", "mean_iou", "f1")


def evaluate_split(predictor, dataset, split_name, resolution="label", overlays_dir=None, skip_bad=False):
    """Evaluates an open predictor on one :class:`DatasetSpec`'s split; returns the report."""
    from navseg_keras.lite.core.datasets import find_dataset_split, validate_split

    split = validate_split(find_dataset_split(dataset, split_name), skip_bad=skip_bad, skip_hint="--skip-bad")
    report = evaluate_predictor(predictor, split, resolution, overlays_dir)
    report.update({"data": dataset.spec, "dataset": dataset.name, "split": split_name,
                   "skipped_pairs": len(split.skipped)})
    return report


def evaluate_path(model_path, spec, split_name, resolution="label", overlays_dir=None, skip_bad=False,
                  ground_ids=None, void_ids=None, fp16=False, threads=2, backend="litert"):
    """Evaluates a ``.keras`` or ``.tflite`` file on ``spec``'s split; returns the report."""
    (dataset,) = dataset_specs(spec, ground_ids, void_ids)
    predictor = load_predictor(model_path, threads, fp16, backend)
    report = evaluate_split(predictor, dataset, split_name, resolution, overlays_dir, skip_bad)
    report.update({"model": str(model_path), "fp16_arithmetic": bool(fp16), "runtime": predictor.kind})
    return report


def evaluate_datasets(model_path, datasets, split_name, resolution="label", overlays_dir=None, skip_bad=False,
                      fp16=False, threads=2, backend="litert"):
    """One report per dataset and the mean of each score over them (``{"datasets", "mean"}``)."""
    predictor = load_predictor(model_path, threads, fp16, backend)
    reports = {}
    for dataset in datasets:
        overlays = None if overlays_dir is None else Path(overlays_dir) / dataset.name
        reports[dataset.name] = evaluate_split(predictor, dataset, split_name, resolution, overlays, skip_bad)
    mean = {key: float(np.mean([r["scores"][key] for r in reports.values()])) for key in SCORE_COLUMNS}
    return {"model": str(model_path), "split": split_name, "fp16_arithmetic": bool(fp16), "runtime": predictor.kind,
            "resolution": next(iter(reports.values()))["resolution"], "datasets": reports, "mean": mean}


def datasets_from_config(path):
    """The datasets (with their groupings) of a recipe's ``data.dataset``: a configs/ name, a YAML
    path (over its ``base:``) or a run folder (its ``config.yaml``)."""
    from navseg_keras.lite.recipe import data_specs, load_config, resolve_config_path

    path = Path(path)
    if path.is_dir():
        path = path / "config.yaml"
    recipe = load_config(resolve_config_path(str(path)))
    return data_specs(None, recipe)


def _row(name, s):
    return f"| {name} | " + " | ".join(f"{s[key]:.4f}" for key in SCORE_COLUMNS) + " |"


def format_markdown(report):
    header = "| data | recall | precision | accuracy | ground IoU | mean IoU | F1 |\n|---|---|---|---|---|---|---|"
    fp16 = " (run with fp16 arithmetic)" if report.get("fp16_arithmetic") else ""
    if "datasets" in report:
        rows = [_row(f"{name} ({r['images']} images)", r["scores"]) for name, r in report["datasets"].items()]
        return "\n".join([f"# Evaluation of {report['model']}{fp16}", "",
                          f"Split `{report['split']}` of {len(rows)} datasets; scored at {report['resolution']}; "
                          "the mean counts every dataset once.", "", header, *rows,
                          _row("**mean over datasets**", report["mean"]), ""])
    d = report["per_image_ground_iou"]
    return "\n".join([
        f"# Evaluation of {report['model']}{fp16}", "",
        f"Data: `{report['data']}`, split `{report['split']}`, {report['images']} images "
        f"({report['skipped_pairs']} skipped); scored at {report['resolution']}.", "",
        header, _row(report["dataset"], report["scores"]), "",
        "Per-image ground IoU: "
        f"mean {d['mean']:.4f}, min {d['min']:.4f}, p10 {d['p10']:.4f}, median {d['median']:.4f}, p90 {d['p90']:.4f}.",
        "",
    ])


def _main(argv):
    parser = ArgumentParser(prog="navseg evaluate", description=__doc__.splitlines()[0])
    parser.add_argument("--model", required=True, help=".keras or .tflite file")
    parser.add_argument("--data", action="append", default=[],
                        help="dataset spec KIND:PATH, e.g. camvid:../shared/datasets/camvid; repeat for several")
    parser.add_argument("--datasets-from", metavar="CONFIG",
                        help="score on the data.dataset of a recipe or run folder, each with its label grouping")
    add_recipe_flags(parser, "eval section (its datasets, else data.dataset, the split and the resolution)")
    parser.add_argument("--split", help=f"the split scored (default: the recipe's eval.split, else {EvalConfig.split})")
    parser.add_argument("--resolution", choices=tuple(RESOLUTIONS),
                        help="score at each label's own resolution (label, the default) or at the model's input size")
    parser.add_argument("--out", help="folder for report.md and report.json (default: runs/eval/MODEL_SPLIT)")
    parser.add_argument("--save-overlays", metavar="DIR", help="write coloured overlays of every image here")
    parser.add_argument("--skip-bad", action="store_true", help="skip bad image/mask pairs instead of stopping")
    parser.add_argument("--fp16", action="store_true", help="run the .tflite file with fp16 arithmetic (XNNPACK)")
    add_threads_flag(parser)
    add_backend_flag(parser)
    args = parser.parse_args(argv)
    args.threads = check_threads(args.threads)
    recipe = load_recipe(args)
    settings = recipe.eval if recipe else EvalConfig()
    args.split, args.resolution = args.split or settings.split, args.resolution or settings.resolution
    datasets = [d for spec in args.data for d in dataset_specs(spec)]
    if args.datasets_from:
        datasets += datasets_from_config(args.datasets_from)
    if recipe is not None and not datasets:
        datasets = data_specs(settings.datasets, recipe)
    if not datasets:
        raise UserError("give --data KIND:PATH (repeat it for several), --datasets-from CONFIG or --config RECIPE")
    names = [d.name for d in datasets]
    if len(set(names)) < len(names):
        twice = sorted({n for n in names if names.count(n) > 1})[0]
        raise UserError(f"two datasets are both named {twice!r}; list each once")
    # Checked before any frame is scored, so a bad path fails now rather than after the work.
    out = check_output_dir(args.out or Path("runs") / "eval" / f"{Path(args.model).stem}_{args.split}", "--out")
    if args.save_overlays:
        check_output_dir(args.save_overlays, "--save-overlays")
    options = dict(fp16=args.fp16, threads=args.threads, backend=args.backend)
    if len(datasets) == 1:
        predictor = load_predictor(args.model, args.threads, args.fp16, args.backend)
        report = evaluate_split(predictor, datasets[0], args.split, args.resolution, args.save_overlays, args.skip_bad)
        report.update({"model": str(args.model), "fp16_arithmetic": bool(args.fp16), "runtime": predictor.kind})
    else:
        report = evaluate_datasets(args.model, datasets, args.split, args.resolution, args.save_overlays,
                                   args.skip_bad, **options)
    print(format_markdown(report), flush=True)  # before the files: a failed write loses no score
    try:
        write_text_atomic(out / "report.json", json.dumps(report, indent=2))
        write_text_atomic(out / "report.md", format_markdown(report))
    except UserError as error:
        raise UserError(f"{error} (the scores are printed above; rerun with --out elsewhere to keep them)") from None
    print(f"wrote {out / 'report.md'} and {out / 'report.json'}")
    return 0


def rescore(model, kind, repo, shared, threads=1):
    """``{dataset: ground IoU}`` of ``model`` by the evaluation a shipped card of ``kind`` states
    (:func:`navseg_keras.lite.zoo.catalog.card_scores`), run as this command runs it, on LiteRT."""
    import tempfile

    from navseg_keras.lite.zoo.catalog import CAMVID_METRICS, evaluation_args

    with tempfile.TemporaryDirectory() as out:
        code = main(["--model", str(model), *evaluation_args(kind, repo, shared), "--split", "val",
                     "--backend", "litert", "--threads", str(threads), "--out", out])
        if code != 0:
            raise UserError(f"{model}: navseg evaluate failed (exit {code}); see its message above")
        report = json.loads((Path(out) / "report.json").read_text())
    if kind == "camvid":
        return {f"camvid:{key}": report["scores"][key] for key in CAMVID_METRICS}
    return {name: row["scores"]["ground_iou"] for name, row in report["datasets"].items()}


def main(argv=None) -> int:
    return run_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
