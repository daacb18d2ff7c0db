"""Trained models side by side: Table 2 on a dataset split and LiteRT latency, in one process.

    python experiments/decoder_compare.py --models saved_models/enet.keras saved_models/navseg_pruned.keras \
        saved_models/navseg_skip_pruned.keras --data camvid:../shared/datasets/camvid \
        [--split val] [--threads 2] [--runs 100] [--no-amx] [--publish docs/reports/skip_decoder.md#decoder_compare]
    python experiments/decoder_compare.py --render-from docs/reports/data/decoder_compare.json   # prints it again

Made to weigh navseg's two decoders (Table 1's ENet-style unpooling decoder and the lighter
``decoder="skip"``) against ENet, each trained the same way: for every ``.keras`` model it scores
the Keras model and, where ``<stem>_int8.tflite`` lies beside it (or in ``tflite/``, as a training run's
export leaves it), that file too (LiteRT, as deployed), a run folder's ``best.keras`` named by its folder;
exports the model to fp32 ``.tflite`` as ``navseg_keras.export`` does; then times every fp32 and int8 file
interleaved at the models' own input size. Ratios are to the first model's fp32 file; IoU differences are in
points (hundredths) against the first model's Keras score. XNNPACK picks its int8 kernels once per process:
run once more with ``--no-amx`` for the int8 rows without Intel AMX (the faster choice for these narrow
models; navseg_keras.lite.runtime.amx).
``--publish DOC#NAME`` writes the table into DOC's generated block NAME and keeps its data in
docs/reports/data/NAME.json; ``--render-from`` prints the table from that data, measuring nothing.
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

from navseg_keras.lite.cli import (
    add_publish_flag,
    check_publish_target,
    printed_from_kept_data,
    publish_table,
)

COLUMNS = ("recall", "precision", "accuracy", "ground_iou")


def render(data):
    """The table of a run's data (what :func:`main` measured), Markdown."""
    rows = data["rows"]
    base_iou, base_ms = rows[0]["ground_iou"], rows[0]["mean_ms"]
    lines = [f"Printed by `{data['command']}` on {data['machine']}, {data['date']}: {data['data']} {data['split']}, "
             f"scored at each label's own resolution; LiteRT latency at {data['threads']} thread"
             f"{'s' if data['threads'] > 1 else ''}, mean of {data['runs']} interleaved runs; XNNPACK on Intel AMX: "
             f"{data['amx']}.", "",
             "| model | file | recall | precision | accuracy | ground IoU | vs first (points) | weights | GMACs | ms | "
             "latency / first fp32 |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['name']} | {r['file']} | " + " | ".join(f"{r[c]:.4f}" for c in COLUMNS)
                     + f" | {100 * (r['ground_iou'] - base_iou):+.2f} | {r['params']:,} | {r['macs'] / 1e9:.3f} | "
                     f"{r['mean_ms']:.2f} | {r['mean_ms'] / base_ms:.3f} |")
    return "\n".join(lines) + "\n"


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is run
        return
    from navseg_keras.lite.cli import add_no_amx_flag, apply_no_amx_flag

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", required=True, help=".keras files; the first is the yardstick")
    parser.add_argument("--data", required=True, help="dataset spec KIND:PATH")
    parser.add_argument("--split", default="val")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--runs", type=int, default=100)
    add_no_amx_flag(parser)
    add_publish_flag(parser, "docs/reports/skip_decoder.md#decoder_compare")
    args = parser.parse_args()
    check_publish_target(parser, args.publish)  # before the minutes of work, not after them
    apply_no_amx_flag(args)
    from navseg_keras.evaluate import evaluate_path
    from navseg_keras.export import convert
    from navseg_keras.lite.runtime import amx
    from navseg_keras.model.io import load_keras_model
    from navseg_keras.timing import profile_models

    keras_files = [Path(m) for m in args.models]
    for path in keras_files:
        if path.suffix != ".keras" or not path.is_file():
            raise SystemExit(f"error: --models takes .keras files; {path} is not one")
    # Run folders hold a best.keras each: name those by their folder.
    names = [path.parent.name if path.stem == "best" else path.stem for path in keras_files]
    if len(set(names)) < len(names):
        names = [f"{path.parent.name}/{path.stem}" for path in keras_files]
    rows = []  # (model, file label, scores, tflite path, the file scored)
    with tempfile.TemporaryDirectory() as tmp:
        for index, (name, path) in enumerate(zip(names, keras_files, strict=True)):
            model = load_keras_model(path, compile=False)
            fp32 = Path(tmp) / f"{index}_{path.stem}_fp32.tflite"
            fp32.write_bytes(convert(model, "fp32"))
            rows.append((name, "fp32", evaluate_path(path, args.data, args.split)["scores"], fp32, path))
            int8 = next((f for f in (path.with_name(f"{path.stem}_int8.tflite"),
                                     path.parent / "tflite" / f"{path.stem}_int8.tflite") if f.exists()), None)
            if int8 is not None:
                rows.append((name, "int8", evaluate_path(int8, args.data, args.split)["scores"], int8, int8))
        timed = profile_models([r[3] for r in rows], (args.threads,), args.runs, warmup=10, measure_memory=False)
    from navseg_keras.lite.core.machine import machine_line
    from navseg_keras.lite.core.provenance import sha256

    data = {"command": "python experiments/decoder_compare.py " + " ".join(sys.argv[1:]), "machine": machine_line(),
            "date": time.strftime("%Y-%m-%d"), "data": args.data, "split": args.split, "threads": args.threads,
            "runs": args.runs, "amx": amx.amx_state(),
            "rows": [{"name": name, "file": label, **{c: round(float(s[c]), 6) for c in COLUMNS},
                      "params": int(t.params), "macs": int(t.macs), "mean_ms": round(float(t.mean_ms), 3),
                      "scored_file": str(scored), "sha256": sha256(scored)}  # which file each row's scores are of
                     for (name, label, s, _, scored), t in zip(rows, timed, strict=True)]}
    publish_table(render, data, args.publish)


if __name__ == "__main__":
    main()
