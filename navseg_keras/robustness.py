"""The corruption benchmark: ground IoU of models under ImageNet-C's and a site robot's corruptions.

``python -m navseg_keras.robustness --model A.tflite [--model B.keras ...] --data camvid:PATH
--split val [--corruptions all|robot|imagenet-c|NAME,...] [--severities 1-5] [--images N]
[--baseline NAME] [--out DIR]`` scores every model clean and under every corruption and
severity, at each label's own resolution, and writes ``robustness.md``, ``robustness.json`` and
``robustness.png`` (a heat map). ``--baseline`` names the model whose errors normalise the
corruption error (mCE; by default a model whose file name contains ``enet``, if any).
"""

import json
import sys
from pathlib import Path

import numpy as np

from navseg_keras.lite.cli import (
    ArgumentParser,
    UserError,
    add_backend_flag,
    add_models_flag,
    add_no_amx_flag,
    add_recipe_flags,
    add_threads_flag,
    apply_no_amx_flag,
    check_positive,
    check_threads,
    load_recipe,
    run_main,
)
from navseg_keras.lite.core.outputs import atomic_target, check_output_dir, write_text_atomic
from navseg_keras.lite.core.textfiles import read_json
from navseg_keras.lite.recipe import EvalConfig
from navseg_keras.lite.scoring.corruption_benchmark import (
    format_markdown,
    plot_heatmap,
    results_from_json,
    run_benchmark,
    summarize,
)
from navseg_keras.lite.scoring.corruptions import CorruptionError, resolve_corruptions, resolve_severities
from navseg_keras.model_files import load_predictor


def _names(paths):
    """Short unique names for the models: the file stem, with as many parent folders as it takes to
    tell apart models whose stems repeat (a/x/m.tflite and b/x/m.tflite are a/x/m and b/x/m); a file
    given twice is refused."""
    resolved = [Path(p).resolve() for p in paths]
    twice = next((p for p, r in zip(paths, resolved, strict=True) if resolved.count(r) > 1), None)
    if twice is not None:
        raise UserError(f"--model {twice}: given twice; list each model once")

    def tail(path, depth):
        return "/".join(path.with_suffix("").parts[-depth:])

    names = []
    for path in resolved:
        depth = 1
        while depth < len(path.parts) and any(tail(q, depth) == tail(path, depth) for q in resolved if q != path):
            depth += 1
        names.append(tail(path, depth))
    return names


def _dataset(args, recipe):
    """The one dataset scored: ``--data``, else the recipe's ``eval.datasets`` or ``data.dataset`` (its grouping kept)."""
    from navseg_keras.lite.core.datasets import dataset_specs
    from navseg_keras.lite.recipe import data_specs

    if args.data:
        return dataset_specs(args.data)[0]
    if recipe is None:
        raise UserError("--data KIND:PATH or --config RECIPE is required (or --from-json to rewrite earlier reports)")
    datasets = data_specs(recipe.eval.datasets, recipe)
    if len(datasets) > 1:
        raise UserError(f"--config {args.config}: its data holds {len(datasets)} datasets "
                        f"({', '.join(d.name for d in datasets)}); the benchmark scores one: give --data or "
                        "--set eval.datasets=KIND:PATH")
    return datasets[0]


def _main(argv):
    parser = ArgumentParser(prog="navseg robustness", description=__doc__.splitlines()[0])
    add_models_flag(parser, help=".tflite or .keras files")
    parser.add_argument("--data", help="dataset spec KIND:PATH, e.g. camvid:../shared/datasets/camvid")
    add_recipe_flags(parser, "eval section (its one dataset, else data.dataset, with its label grouping, and the split)")
    parser.add_argument("--split", help="the split scored (default: the recipe's eval.split, else val)")
    parser.add_argument("--corruptions", default="all", help="names and groups: all, imagenet-c, imagenet-c-extra, robot")
    parser.add_argument("--severities", default="1-5", help="e.g. 1-5 or 1,3,5")
    parser.add_argument("--images", type=int, help="score the first N pairs only (evenly spaced)")
    parser.add_argument("--baseline", help="model name for mCE (default: the one named like enet, if any)")
    parser.add_argument("--seed", type=int, default=0, help="seeds every corruption, per image")
    parser.add_argument("--skip-bad", action="store_true", help="skip bad image/mask pairs instead of stopping")
    parser.add_argument("--out", default="robustness_out", help="folder for robustness.json, the tables and the plot")
    parser.add_argument("--from-json", metavar="JSON", help="write the reports again from an earlier robustness.json "
                                                            "(no model is run; --model and --data are not needed)")
    add_threads_flag(parser)
    add_backend_flag(parser)
    add_no_amx_flag(parser)
    args = parser.parse_args(argv)
    if args.from_json:
        return _rewrite(Path(args.from_json), Path(args.out))
    recipe = load_recipe(args)
    dataset = _dataset(args, recipe)
    args.split = args.split or (recipe.eval.split if recipe else EvalConfig.split)
    if not args.models:
        raise UserError("--model is required (or --from-json to rewrite earlier reports)")
    args.threads = check_threads(args.threads)
    out = check_output_dir(args.out, "--out")  # before the benchmark's hours, not after them
    try:
        corruptions = resolve_corruptions(args.corruptions)
        severities = resolve_severities(args.severities)
    except CorruptionError as error:
        raise UserError(str(error)) from None
    apply_no_amx_flag(args)
    from navseg_keras.lite.core.datasets import find_split, validate_split

    split = validate_split(find_split(dataset.spec, args.split, dataset.ground_ids, dataset.void_ids),
                           skip_bad=args.skip_bad, skip_hint="--skip-bad")
    if args.images is not None:
        check_positive(args.images, "--images")
        picks = np.linspace(0, len(split.pairs) - 1, min(args.images, len(split.pairs))).round().astype(int)
        split.pairs = [split.pairs[i] for i in picks]
    names = _names(args.models)
    predictors = {name: load_predictor(path, args.threads, backend=args.backend)
                  for name, path in zip(names, args.models, strict=True)}
    baseline = args.baseline or next((n for n in names if "enet" in n.lower()), None)
    if baseline is not None and baseline not in predictors:
        raise UserError(f"--baseline {baseline}: not one of the models ({', '.join(names)})")
    results = summarize(run_benchmark(predictors, split, corruptions, severities, args.seed), baseline)
    command = "python -m navseg_keras.robustness " + " ".join(argv if argv is not None else sys.argv[1:])
    header = (f"Printed by `{command}`: {len(split.pairs)} images of `{dataset.spec}` split {args.split}, scored at "
              f"each label's own resolution; mCE against {baseline or 'no baseline'}.")
    payload = {"command": command, "header": header, "data": dataset.spec, "split": args.split,
               "images": len(split.pairs), "severities": severities, "baseline": baseline,
               "models": dict(zip(names, args.models, strict=True)), "results": results}
    return _write(payload, out)


class _NotPlotted(Exception):
    """No heat map was drawn (matplotlib is absent)."""


def _write(payload, out):
    out = check_output_dir(out, "--out")
    markdown = format_markdown(payload["results"], payload["severities"], payload["header"])
    print(markdown, flush=True)  # before the files: a failed write loses no score
    try:
        write_text_atomic(out / "robustness.json", json.dumps(payload, indent=2))
        write_text_atomic(out / "robustness.md", markdown)
        with atomic_target(out / "robustness.png") as tmp:
            plotted = plot_heatmap(payload["results"], payload["severities"], tmp)
            if not plotted:  # no matplotlib: leave any earlier heat map as it is
                raise _NotPlotted
    except _NotPlotted:
        pass
    except UserError as error:
        raise UserError(f"{error} (the scores are printed above; rerun with --from-json and another --out once "
                        "robustness.json is kept, or the whole run)") from None
    print(f"wrote {out / 'robustness.md'}, {out / 'robustness.json'}"
          + (f" and {out / 'robustness.png'}" if plotted else " (no heat map: pip install matplotlib)"))
    return 0


def _rewrite(path, out):
    """The reports of an earlier run, written again (after a change to the report's format)."""
    payload = read_json(path, "--from-json")
    try:
        severities, results = results_from_json(payload)
        command = str(payload["command"])
        header = payload.get("header", f"Printed by `{command}`.")
        if not isinstance(header, str):
            raise ValueError("its header is not text")
        payload.update(header=header, severities=severities, results=results)
    except (ValueError, KeyError, TypeError, AttributeError, ZeroDivisionError, OverflowError) as error:
        what = f"no {error}" if isinstance(error, KeyError) else str(error)
        raise UserError(f"--from-json {path}: not a robustness.json written by this command ({what})") from None
    return _write(payload, out)


def main(argv=None) -> int:
    return run_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
