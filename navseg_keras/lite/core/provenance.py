"""Results keyed by what they came from: a cached result records the SHA-256 of its input files and
its settings, and is redone when either differs (not merely when its file is missing).

    python -m navseg_keras.lite.core.provenance check OUTPUT INPUT... [--setting KEY=VALUE ...]
    python -m navseg_keras.lite.core.provenance record OUTPUT INPUT... [--setting KEY=VALUE ...]

``check`` exits 0 when OUTPUT exists and its stamp (OUTPUT.provenance.json) names the same inputs'
contents and settings, else 1; ``record`` writes the stamp after a step succeeded. Shell scripts use
them to skip only what is still current; Python uses :func:`load_current` and :func:`save_keyed`.
"""

import argparse
import hashlib
import json
import sys
from pathlib import Path

from navseg_keras.lite.core.outputs import write_text_atomic


def sha256(path):
    digest = hashlib.sha256()
    with open(path, "rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def content_key(files=(), **settings):
    """What a result came from: each input file's SHA-256 (by the path given) and the settings."""
    return {"files": {str(path): sha256(path) for path in files}, "settings": settings}


def load_current(path, key):
    """The JSON result at ``path`` when it was made from ``key`` (:func:`content_key`), else None."""
    path = Path(path)
    if not path.exists():
        return None
    stored = json.loads(path.read_text())
    return stored.get("result") if stored.get("key") == key else None


def save_keyed(path, key, result):
    """Writes ``result`` to ``path`` with the ``key`` it came from."""
    write_text_atomic(path, json.dumps({"key": key, "result": result}, indent=1))


def _stamp(output):
    return Path(str(output) + ".provenance.json")


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m navseg_keras.lite.core.provenance", description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("check", "record"))
    parser.add_argument("output")
    parser.add_argument("inputs", nargs="*")
    parser.add_argument("--setting", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args(argv)
    key = content_key(args.inputs, **dict(s.split("=", 1) for s in args.setting))
    if args.action == "record":
        save_keyed(_stamp(args.output), key, {"output": args.output})
        return 0
    current = Path(args.output).exists() and load_current(_stamp(args.output), key) is not None
    if not current:
        print(f"{args.output}: not made from these inputs and settings; redoing it", file=sys.stderr)
    return 0 if current else 1


if __name__ == "__main__":
    raise SystemExit(main())
