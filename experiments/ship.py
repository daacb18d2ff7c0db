"""Ships candidate models into saved_models/: the one step that writes there.

    python experiments/ship.py NAME [NAME ...] [--from runs/zoo] [--to saved_models] [--dry-run]

A candidate is NAME.md (its card), NAME.keras and NAME_{fp32,fp16,int8}.tflite in --from, staged by a
reproduction script (experiments/model_cards.py and experiments/general_report.py write there; no
other script writes into saved_models/). Each is refused, with what differs, unless its int8 file
scores what its card states by the evaluation the card names (navseg_keras.evaluate.rescore: each val
split at its labels' resolution, each stated score within 0.002). Then it prints what it replaces (each
file's SHA-256 before and after, the card's scores before and after), copies the files and the card,
and takes the candidate's row of --from/README.md into --to/README.md (the other rows kept).
"""

import argparse
import hashlib
import shutil
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
QUANTS = ("fp32", "fp16", "int8")


def digest(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:12] if Path(path).exists() else "absent"


def files_of(folder, name):
    return [p for p in [folder / f"{name}.keras", *(folder / f"{name}_{q}.tflite" for q in QUANTS)] if p.exists()]


def index_row(readme, name):
    """The row of an index (README.md) that links ``name``'s card, or None."""
    if not readme.exists():
        return None
    return next((line for line in readme.read_text().splitlines() if f"]({name}.md)" in line), None)


def check(candidates, name):
    """The candidate's card scores, re-measured; raises SystemExit naming what is wrong."""
    from navseg_keras.evaluate import rescore
    from navseg_keras.lite.zoo import card_scores, differences

    card, int8 = candidates / f"{name}.md", candidates / f"{name}_int8.tflite"
    for path in (card, int8):
        if not path.exists():
            raise SystemExit(f"{name}: {path} is missing; stage the candidate with its reproduction script first")
    if index_row(candidates / "README.md", name) is None:
        raise SystemExit(f"{name}: {candidates / 'README.md'} has no row for it; its reproduction script writes one")
    kind, stated = card_scores(card)
    measured = rescore(int8, kind, REPO, SHARED)
    if wrong := differences(stated, measured):
        raise SystemExit(f"{name}: refused, {int8.name} does not score what {card.name} states: "
                         + "; ".join(f"{d} card {s:.4f}, measured {m}" for d, s, m in wrong))
    return stated


def ship(candidates, target, name, stated, dry_run=False):
    from navseg_keras.lite.zoo import card_scores

    card = target / f"{name}.md"
    before = card_scores(card)[1] if card.exists() else None
    print(f"{name}: scores {stated}" + (f" (shipped: {before})" if before else " (new)"))
    for source in [*files_of(candidates, name), candidates / f"{name}.md"]:
        print(f"  {source.name}: {digest(target / source.name)} -> {digest(source)}")
        if not dry_run:
            shutil.copy(source, target / source.name)
    row = index_row(candidates / "README.md", name)
    readme = target / "README.md"
    lines = readme.read_text().splitlines() if readme.exists() else ["# Trained models", "", "| model | files | card |",
                                                                      "|---|---|---|"]
    lines = [row if f"]({name}.md)" in line else line for line in lines]
    if row not in lines:
        lines.append(row)
    if not dry_run:
        readme.write_text("\n".join(lines) + "\n")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="+", metavar="NAME")
    parser.add_argument("--from", dest="candidates", default=str(REPO / "runs" / "zoo"))
    parser.add_argument("--to", default=str(REPO / "saved_models"))
    parser.add_argument("--dry-run", action="store_true", help="check and say what would be replaced; copy nothing")
    args = parser.parse_args(argv)
    candidates, target = Path(args.candidates), Path(args.to)
    if not target.is_dir():
        raise SystemExit(f"--to {target}: no such folder (saved_models/ of the checkout, or a copy of it)")
    checked = {name: check(candidates, name) for name in args.names}  # every one checked before any is shipped
    for name, stated in checked.items():
        ship(candidates, target, name, stated, args.dry_run)
    print(("would ship " if args.dry_run else "shipped ") + ", ".join(checked) + f" into {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
