"""Trained models side by side: Table 2 on a dataset split and LiteRT latency, in one process.

    python experiments/decoder_compare.py --models saved_models/enet.keras saved_models/navseg_pruned.keras \
        saved_models/navseg_skip_pruned.keras --data camvid:../shared/datasets/camvid \
        [--split val] [--threads 2] [--runs 100] [--no-amx]

Made to weigh navseg's two decoders (Table 1's ENet-style unpooling decoder and the lighter
``decoder="skip"``) against ENet, each trained the same way: for every ``.keras`` model it scores
the Keras model and, where ``<stem>_int8.tflite`` lies beside it, that file too (LiteRT, as
deployed); exports the model to fp32 ``.tflite`` as ``navseg_keras.export`` does; then times
every fp32 and int8 file interleaved at the models' own input size. Ratios are to the first
model's fp32 file; IoU differences are in points (hundredths) against the first model's Keras
score. XNNPACK picks its int8 kernels once per process: run once more with ``--no-amx`` for the
int8 rows without Intel AMX (the faster choice for these narrow models; navseg_keras.lite.runtime.amx).
"""

import argparse
import tempfile
from pathlib import Path


def main():
    from navseg_keras.lite.cli import add_no_amx_flag, apply_no_amx_flag

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", required=True, help=".keras files; the first is the yardstick")
    parser.add_argument("--data", required=True, help="dataset spec KIND:PATH")
    parser.add_argument("--split", default="val")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--runs", type=int, default=100)
    add_no_amx_flag(parser)
    args = parser.parse_args()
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
    # Run folders hold best.keras each: name those by their folder.
    unique = len({p.stem for p in keras_files}) == len(keras_files)
    rows = []  # (model, file label, scores, tflite path)
    with tempfile.TemporaryDirectory() as tmp:
        for index, path in enumerate(keras_files):
            name = path.stem if unique else f"{path.parent.name}/{path.stem}"
            model = load_keras_model(path, compile=False)
            fp32 = Path(tmp) / f"{index}_{path.stem}_fp32.tflite"
            fp32.write_bytes(convert(model, "fp32"))
            rows.append((name, "fp32", evaluate_path(path, args.data, args.split)["scores"], fp32))
            int8 = path.with_name(f"{path.stem}_int8.tflite")
            if int8.exists():
                rows.append((name, "int8", evaluate_path(int8, args.data, args.split)["scores"], int8))
        timed = profile_models([r[3] for r in rows], (args.threads,), args.runs, warmup=10, measure_memory=False)
    print(f"{args.data} {args.split}; LiteRT latency at {args.threads} thread(s), mean of {args.runs} interleaved "
          f"runs; XNNPACK on Intel AMX: {amx.amx_state()}")
    width = max(22, *(len(r[0]) for r in rows))
    print(f"{'model':<{width}} {'file':<5} {'recall':>7} {'precis.':>7} {'accur.':>7} {'grd IoU':>7} {'vs 1st':>7} "
          f"{'weights':>8} {'GMACs':>6} {'ms':>7} {'lat/1st':>7}")
    base_iou, base_ms = rows[0][2]["ground_iou"], timed[0].mean_ms
    for (name, label, s, _), t in zip(rows, timed, strict=True):
        print(f"{name:<{width}} {label:<5} {s['recall']:7.4f} {s['precision']:7.4f} {s['accuracy']:7.4f} "
              f"{s['ground_iou']:7.4f} {100 * (s['ground_iou'] - base_iou):+7.2f} {t.params:8,} "
              f"{t.macs / 1e9:6.3f} {t.mean_ms:7.2f} {t.mean_ms / base_ms:7.3f}")


if __name__ == "__main__":
    main()
