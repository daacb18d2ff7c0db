"""Ships candidate models into saved_models/: the one step that writes there.

    python experiments/ship.py NAME [NAME ...] [--from runs/zoo] [--to saved_models] [--dry-run]
    python experiments/ship.py --render    # rewrite the cards, saved_models/README.md and the README's
                                           # model table from saved_models/zoo.yaml

A candidate is NAME.yaml (its zoo entry: files, config, data, purpose, scores), NAME.keras and
NAME_{fp32,fp16,int8}.tflite in --from, staged by a reproduction script (experiments/stage_camvid.py and
experiments/stage_general.py write there; no other script writes into saved_models/). Each is refused,
with what differs, unless its int8 file scores what its entry states by the evaluation the entry names
(navseg_keras.evaluate.rescore: each val split at its labels' resolution, each stated score within
0.002). Then it prints what it replaces (each file's SHA-256 before and after, the scores before and
after), copies the files, merges the entry into --to/zoo.yaml and renders every card and the index
from it (navseg_keras/lite/zoo/catalog.py), and the README's model table and docs/reports/generalization.md
(navseg_keras/lite/zoo/report.py) when --to is this checkout's saved_models/.
"""

import argparse
import hashlib
import shutil
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


def digest(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:12] if Path(path).exists() else "absent"


def candidate(candidates, name, zoo):
    """The staged entry of ``name`` as a zoo model (checked against ``zoo``'s datasets)."""
    from navseg_keras.lite.core.errors import UserError
    from navseg_keras.lite.core.textfiles import read_yaml
    from navseg_keras.lite.zoo.catalog import parse_model

    path = candidates / f"{name}.yaml"
    if not path.exists():
        raise SystemExit(f"{name}: {path} is missing; stage the candidate with its reproduction script first")
    try:
        staged = parse_model(read_yaml(path, "the candidate"), zoo, str(path))
    except UserError as error:
        raise SystemExit(f"{name}: refused, {error}") from None
    if staged.name != name:
        raise SystemExit(f"{name}: refused, {path} names the model {staged.name!r}")
    for file in staged.files:
        if not (candidates / file).is_file():
            raise SystemExit(f"{name}: {candidates / file} is missing; its entry lists it")
    return staged


def check(candidates, name, zoo):
    """The candidate's model, its int8 scores re-measured; raises SystemExit naming what is wrong."""
    from navseg_keras.evaluate import rescore
    from navseg_keras.lite.zoo.catalog import card_scores, differences, other_scores

    model = candidate(candidates, name, zoo)
    kind, stated = card_scores(model)
    int8 = candidates / model.int8_file()
    wrong = differences(stated, rescore(int8, kind, REPO, SHARED))
    if others := other_scores(model):
        wrong += differences(others, rescore(int8, "general", REPO, SHARED))
    if wrong:
        raise SystemExit(f"{name}: refused, {int8.name} does not score what {name}.yaml states: "
                         + "; ".join(f"{d} stated {s:.4f}, measured {m}" for d, s, m in wrong))
    return model


def render(zoo, target, dry_run=False):
    """Writes every file rendered from ``zoo`` into ``target`` (and, for the checkout's zoo, the README's
    table and docs/reports/generalization.md)."""
    from navseg_keras.lite.zoo.catalog import dump_zoo, rendered
    from navseg_keras.lite.zoo.report import repo_files

    outputs = {target / name: text for name, text in rendered(zoo).items()}
    outputs[target / "zoo.yaml"] = dump_zoo(zoo)
    if target.resolve() == (REPO / "saved_models").resolve():
        outputs |= repo_files(zoo, REPO)
    changed = [path for path, text in outputs.items()
               if not path.exists() or path.read_text(encoding="utf-8") != text]
    for path in changed:
        print(f"  {'would rewrite' if dry_run else 'rewrote'} {path}")
        if not dry_run:
            path.write_text(outputs[path], encoding="utf-8")
    return changed


def ship(candidates, target, zoo, model, dry_run=False):
    from navseg_keras.lite.zoo.catalog import card_scores, with_model

    old = next((m for m in zoo.models if m.name == model.name), None)
    before = card_scores(old)[1] if old else None
    print(f"{model.name}: scores {card_scores(model)[1]}" + (f" (shipped: {before})" if before else " (new)"))
    for file in model.files:
        print(f"  {file}: {digest(target / file)} -> {digest(candidates / file)}")
        if not dry_run:
            shutil.copy(candidates / file, target / file)
    for file in sorted(set(old.files if old else ()) - set(model.files)):
        print(f"  {file}: {digest(target / file)} -> removed (the new entry does not list it)")
        if not dry_run:
            (target / file).unlink(missing_ok=True)
    return with_model(zoo, model)


def main(argv=None):
    from navseg_keras.lite.core.errors import UserError
    from navseg_keras.lite.zoo.catalog import load_zoo

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", metavar="NAME")
    parser.add_argument("--from", dest="candidates", default=str(REPO / "runs" / "zoo"))
    parser.add_argument("--to", default=str(REPO / "saved_models"))
    parser.add_argument("--dry-run", action="store_true", help="check and say what would be replaced; copy nothing")
    parser.add_argument("--render", action="store_true",
                        help="ship nothing: rewrite the cards, the index and the README's table from --to/zoo.yaml")
    args = parser.parse_args(argv)
    candidates, target = Path(args.candidates), Path(args.to)
    if not target.is_dir():
        raise SystemExit(f"--to {target}: no such folder (saved_models/ of the checkout, or a copy of it)")
    if not args.names and not args.render:
        parser.error("name the candidates to ship, or give --render")
    try:
        zoo = load_zoo(target)
    except UserError as error:
        raise SystemExit(str(error)) from None
    checked = [check(candidates, name, zoo) for name in args.names]  # every one checked before any is shipped
    for model in checked:
        zoo = ship(candidates, target, zoo, model, args.dry_run)
    changed = render(zoo, target, args.dry_run)
    if checked:
        print(("would ship " if args.dry_run else "shipped ") + ", ".join(m.name for m in checked) + f" into {target}")
    else:
        print(f"{len(changed)} files {'would change' if args.dry_run else 'rewritten'} from {target / 'zoo.yaml'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
