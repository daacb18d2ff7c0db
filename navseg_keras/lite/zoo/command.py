"""``navseg zoo``: the shipped models, from saved_models/zoo.yaml (TensorFlow-free).

    navseg zoo                      # one line a model: purpose, input, size, int8 scores, licence
    navseg zoo --purpose recommended
    navseg zoo --check              # exit 1, naming each, when a file on disk disagrees with zoo.yaml
"""

from pathlib import Path

from navseg_keras.lite.cli import ArgumentParser, run_main
from navseg_keras.lite.zoo.catalog import EVALUATIONS, PURPOSES, ZOO_FILE, check, licence_short, load_zoo
from navseg_keras.lite.zoo.report import repo_problems

CHECKOUT_ZOO = Path(__file__).resolve().parents[3] / "saved_models"


def default_zoo():
    """./saved_models when there is one, else the checkout's (an editable install)."""
    return Path("saved_models") if (Path("saved_models") / ZOO_FILE).is_file() else CHECKOUT_ZOO


def describe(zoo, model):
    scores = model.scores["int8"]
    splits = EVALUATIONS[model.evaluation][0]
    cells = ", ".join(f"{zoo.datasets[s].title} {scores[s]['ground_iou']:.4f}" for s in splits)
    return (f"{model.name:<30} {model.purpose:<19} {model.input_size:>8} {model.parameters:>9,} params  "
            f"int8 ground IoU {cells}  [{licence_short(zoo, model)}]")


def _main(argv):
    parser = ArgumentParser(prog="navseg zoo", description="The shipped models, from saved_models/zoo.yaml.")
    parser.add_argument("--zoo", default=None,
                        help="the zoo's folder or its zoo.yaml (default: ./saved_models, else the checkout's)")
    parser.add_argument("--purpose", choices=sorted(PURPOSES), help="list the models of this purpose only")
    parser.add_argument("--check", action="store_true",
                        help="say what on disk disagrees with zoo.yaml (files, cards, the index); exit 1 if anything")
    args = parser.parse_args(argv)
    zoo = load_zoo(args.zoo or default_zoo())
    if args.check:
        repo = zoo.folder().parent if (zoo.folder().parent / "configs").is_dir() else None
        problems = check(zoo, repo) + (repo_problems(zoo, repo) if repo else [])
        for line in problems:
            print(line)
        print(f"{zoo.path}: {len(zoo.models)} models, " + (f"{len(problems)} problems" if problems else "all agree"))
        return 1 if problems else 0
    for model in zoo.models:
        if args.purpose in (None, model.purpose):
            print(describe(zoo, model))
    return 0


def main(argv=None) -> int:
    return run_main(_main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
