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
import time
from pathlib import Path

import numpy as np

from navseg_keras.lite.cli import (
    ArgumentParser,
    UserError,
    add_backend_flag,
    add_models_flag,
    add_no_amx_flag,
    add_threads_flag,
    apply_no_amx_flag,
    check_positive,
    check_threads,
    run_main,
)
from navseg_keras.lite.corruptions import CorruptionError, resolve_corruptions, resolve_severities
from navseg_keras.lite.outputs import atomic_target, check_output_dir, write_text_atomic
from navseg_keras.lite.robustness import format_markdown, plot_heatmap, run_benchmark, summarize
from navseg_keras.predictors import load_predictor


def _names(paths):
    """Short unique names for the models: file stems, with the parent folder where stems repeat."""
    stems = [Path(p).stem for p in paths]
    return [f"{Path(p).parent.name}/{Path(p).stem}" if stems.count(Path(p).stem) > 1 else Path(p).stem for p in paths]


def _main(argv):
    parser = ArgumentParser(prog="python -m navseg_keras.robustness", description=__doc__.splitlines()[0])
    add_models_flag(parser, help=".tflite or .keras files")
    parser.add_argument("--data", help="dataset spec KIND:PATH, e.g. camvid:../shared/datasets/camvid")
    parser.add_argument("--split", default="val")
    parser.add_argument("--corruptions", default="all", help="names and groups: all, imagenet-c, imagenet-c-extra, robot")
    parser.add_argument("--severities", default="1-5", help="e.g. 1-5 or 1,3,5")
    parser.add_argument("--images", type=int, help="score the first N pairs only (evenly spaced)")
    parser.add_argument("--baseline", help="model name for mCE (default: the one named like enet, if any)")
    parser.add_argument("--seed", type=int, default=0, help="seeds every corruption, per image")
    parser.add_argument("--skip-bad", action="store_true", help="skip bad image/mask pairs instead of stopping")
    parser.add_argument("--out", default="robustness_out")
    parser.add_argument("--from-json", metavar="JSON", help="write the reports again from an earlier robustness.json "
                                                            "(no model is run; --model and --data are not needed)")
    add_threads_flag(parser)
    add_backend_flag(parser)
    add_no_amx_flag(parser)
    args = parser.parse_args(argv)
    if args.from_json:
        return _rewrite(Path(args.from_json), Path(args.out))
    if not args.models or not args.data:
        raise UserError("--model and --data are required (or --from-json to rewrite earlier reports)")
    args.threads = check_threads(args.threads)
    out = check_output_dir(args.out, "--out")  # before the benchmark's hours, not after them
    try:
        corruptions = resolve_corruptions(args.corruptions)
        severities = resolve_severities(args.severities)
    except CorruptionError as error:
        raise UserError(str(error)) from None
    apply_no_amx_flag(args)
    from navseg_keras.lite.datasets import find_split, validate_split

    split = validate_split(find_split(args.data, args.split), skip_bad=args.skip_bad, skip_hint="--skip-bad")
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
    started = time.time()

    def progress(done, total):
        print(f"\r{done}/{total} corruption x severity cells, {time.time() - started:.0f} s", end="",
              file=sys.stderr, flush=True)

    results = summarize(run_benchmark(predictors, split, corruptions, severities, args.seed, progress), baseline)
    print(file=sys.stderr)
    command = "python -m navseg_keras.robustness " + " ".join(argv if argv is not None else sys.argv[1:])
    header = (f"Printed by `{command}`: {len(split.pairs)} images of `{args.data}` split {args.split}, scored at "
              f"each label's own resolution; mCE against {baseline or 'no baseline'}.")
    payload = {"command": command, "header": header, "data": args.data, "split": args.split,
               "images": len(split.pairs), "severities": severities, "baseline": baseline,
               "models": dict(zip(names, args.models, strict=True)), "results": results}
    return _write(payload, out)


class _NotPlotted(Exception):
    """No heat map was drawn (matplotlib is absent)."""


def _write(payload, out):
    out = check_output_dir(out, "--out")
    write_text_atomic(out / "robustness.json", json.dumps(payload, indent=2))
    markdown = format_markdown(payload["results"], payload["severities"], payload["header"])
    write_text_atomic(out / "robustness.md", markdown)
    try:
        with atomic_target(out / "robustness.png") as tmp:
            plotted = plot_heatmap(payload["results"], payload["severities"], tmp)
            if not plotted:  # no matplotlib: leave any earlier heat map as it is
                raise _NotPlotted
    except _NotPlotted:
        pass
    except OSError as error:
        raise UserError(f"cannot write {out / 'robustness.png'} ({error.strerror}); choose another --out") from None
    print(markdown)
    print(f"wrote {out / 'robustness.md'}, {out / 'robustness.json'}"
          + (f" and {out / 'robustness.png'}" if plotted else " (no heat map: pip install matplotlib)"))
    return 0


def _rewrite(path, out):
    """The reports of an earlier run, written again (after a change to the report's format)."""
    try:
        payload = json.loads(path.read_text())
        severities = [int(s) for s in payload["severities"]]
        results = {name: {"clean": r["clean"], "corruptions": {c: {int(s): cell for s, cell in by.items()}
                                                              for c, by in r["corruptions"].items()}}
                   for name, r in payload["results"].items()}
    except (OSError, ValueError, KeyError) as error:
        raise UserError(f"--from-json {path}: not a robustness.json written by this command ({error})") from None
    payload.update(severities=severities, results=summarize(results, payload.get("baseline")))
    payload.setdefault("header", f"Printed by `{payload['command']}`.")
    return _write(payload, out)


def main(argv=None) -> int:
    return run_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
