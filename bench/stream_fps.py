"""Model-only fps against end-to-end stream fps on a real video, and the start-up footprint.

    python bench/stream_fps.py [--video ../shared/videos/solidWhiteRight.mp4] [--model M.tflite]
                               [--keras M.keras] [--threads 2]

Runs the stream (decode, preprocess, inference, postprocess, overlay encode) over the video and
prints model-only fps, end-to-end fps and their ratio (target >= 0.9), flicker with and without
``--smooth 0.6``, and, for the .tflite path against the .keras path, the time to the first
processed frame and peak resident memory, each measured in a fresh process.
"""

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

PROBE = """
import json, sys, time
start = time.perf_counter()
from navseg_keras.profile import own_peak_rss_kb
from navseg_keras.lite.stream import run_stream
from navseg_keras.predictors import load_predictor
predictor = load_predictor(sys.argv[1], 2)
summary = run_stream(predictor, sys.argv[2], max_frames=int(sys.argv[3]))
print(json.dumps({"first_frame_s": round(time.perf_counter() - start - (summary["frames_processed"] - 1)
                  / max(summary["end_to_end_fps"], 1e-9), 3),
                  "tensorflow_imported": "tensorflow" in sys.modules,
                  "peak_rss_mb": round(own_peak_rss_kb() / 1024, 1)}))
"""


def _default_models(folder):
    from navseg_keras.export import convert
    from navseg_keras.model.builders import build_navseg

    model = build_navseg((256, 512, 3), width=64)
    keras_path, tflite_path = Path(folder) / "navseg64.keras", Path(folder) / "navseg64_fp32.tflite"
    model.save(keras_path)
    tflite_path.write_bytes(convert(model, "fp32"))
    return tflite_path, keras_path


def footprint(model, video, frames=20):
    result = subprocess.run([sys.executable, "-c", PROBE, str(model), str(video), str(frames)], cwd=REPO,
                            capture_output=True, text=True, timeout=600)
    if result.returncode != 0:
        raise SystemExit(result.stderr[-2000:])
    return json.loads(result.stdout.strip().splitlines()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--video", default=str(REPO.parent / "shared" / "videos" / "solidWhiteRight.mp4"))
    parser.add_argument("--model", help=".tflite model (default: an untrained navseg-64 at 512x256)")
    parser.add_argument("--keras", help=".keras model for the footprint comparison")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    if not Path(args.video).exists():
        raise SystemExit(f"video not found: {args.video}")
    from navseg_keras.lite.stream import format_summary, run_stream
    from navseg_keras.predictors import load_predictor

    with tempfile.TemporaryDirectory() as tmp:
        tflite_path, keras_path = (Path(args.model), Path(args.keras) if args.keras else None) if args.model \
            else _default_models(tmp)
        predictor = load_predictor(tflite_path, args.threads)
        summary = run_stream(predictor, args.video, output=Path(tmp) / "overlay.mkv")
        smoothed = run_stream(predictor, args.video, smooth=0.6)
        print(format_summary(summary))
        ratio = summary["end_to_end_fps"] / summary["model_only_fps"]
        print(f"\nmodel-only {summary['model_only_fps']} fps, end-to-end {summary['end_to_end_fps']} fps "
              f"(with overlay video encode): ratio {ratio:.3f} (target >= 0.9)")
        print(f"flicker (pixels changing class per frame): raw {summary['mean_flicker']}, "
              f"--smooth 0.6 {smoothed['mean_flicker']}")
        rows = [("tflite", footprint(tflite_path, args.video))]
        if keras_path is not None:
            rows.append(("keras", footprint(keras_path, args.video)))
        for name, row in rows:
            print(f"{name:>6}: first frame after {row['first_frame_s']} s, peak RSS {row['peak_rss_mb']} MB, "
                  f"TensorFlow imported: {row['tensorflow_imported']}")
        if len(rows) == 2:
            print(f"tflite / keras: start-up {rows[0][1]['first_frame_s'] / rows[1][1]['first_frame_s']:.3f}, "
                  f"memory {rows[0][1]['peak_rss_mb'] / rows[1][1]['peak_rss_mb']:.3f}")


if __name__ == "__main__":
    main()
