"""Model-only fps against end-to-end stream fps on a real video, and the start-up footprint.

    python bench/stream_fps.py [--video ../shared/videos/solidWhiteRight.mp4] [--model M.tflite]
                               [--keras M.keras] [--threads 2]
    python bench/stream_fps.py --backends litert,openvino [--load 1] [--repeats 3] [--model M.tflite]

Runs the stream (decode, preprocess, inference, postprocess, overlay encode) over the video and
prints model-only fps, end-to-end fps and their ratio (target >= 0.9), flicker with and without
``--smooth 0.6``, and, for the .tflite path against the .keras path, the time to the first
processed frame and peak resident memory, each measured in a fresh process.

With ``--backends`` it instead runs the whole stream (no overlay video) on each runtime in turn,
``--repeats`` rounds alternating between them, with ``--load N`` cores kept busy as a robot's SLAM
would keep them, and prints each runtime's median end-to-end and model-only fps and their ratios
to the first runtime's.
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
from navseg_keras.profiling import own_peak_rss_kb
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
    parser.add_argument("--backends", help="comma-separated runtimes to compare (litert,openvino); an "
                        "OpenVINO IR .xml may be given as --model too, with --backends openvino")
    parser.add_argument("--load", type=int, default=0, metavar="N", help="cores kept busy (with --backends)")
    parser.add_argument("--repeats", type=int, default=3, help="alternated rounds (with --backends)")
    args = parser.parse_args()
    if not Path(args.video).exists():
        raise SystemExit(f"video not found: {args.video}")
    from navseg_keras.lite.stream import format_summary, run_stream
    from navseg_keras.predictors import load_predictor

    with tempfile.TemporaryDirectory() as tmp:
        tflite_path, keras_path = (Path(args.model), Path(args.keras) if args.keras else None) if args.model \
            else _default_models(tmp)
        if args.backends:
            return compare_backends(tflite_path, args.video, args.backends.split(","), args.threads, args.load,
                                    args.repeats)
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


def compare_backends(model, video, backends, threads, load, repeats):
    """The whole stream on each runtime, alternated, under ``load`` busy cores; prints medians."""
    import numpy as np

    from navseg_keras.lite.stream import run_stream
    from navseg_keras.predictors import load_predictor
    from navseg_keras.profiling import busy_cores

    predictors = {b: load_predictor(model, threads, backend=b) for b in backends}
    runs = {b: [] for b in backends}
    with busy_cores(load):
        for _ in range(repeats):
            for backend, predictor in predictors.items():
                runs[backend].append(run_stream(predictor, video))
    print(f"{Path(model).name} on {Path(video).name}, {threads} thread(s), {load} core(s) kept busy, "
          f"median of {repeats} alternated runs:")
    first = None
    for backend, summaries in runs.items():
        e2e = float(np.median([s["end_to_end_fps"] for s in summaries]))
        model_only = float(np.median([s["model_only_fps"] for s in summaries]))
        first = first or (e2e, model_only)
        print(f"  {backend:<9} ({predictors[backend].kind}): end-to-end {e2e:6.1f} fps (x{e2e / first[0]:.2f}), "
              f"model only {model_only:6.1f} fps (x{model_only / first[1]:.2f}), "
              f"{summaries[0]['frames_processed']} frames")


if __name__ == "__main__":
    main()
