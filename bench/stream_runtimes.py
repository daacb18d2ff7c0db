"""The whole stream (decode, model, free space) on LiteRT against OpenVINO, with cores kept busy, side by side.

    python bench/stream_runtimes.py [--models A.tflite B.tflite] [--threads 2] [--load 1] [--repeats 3]
                                    [--publish docs/reports/onboard.md#stream_runtimes]
    python bench/stream_runtimes.py --render-from docs/reports/data/stream_runtimes.json   # that table again

Each model is loaded once per runtime, and ``navseg stream``'s engine runs over the whole shared video on each
runtime in turn, ``--repeats`` alternated rounds, while ``--load`` spinning processes keep cores busy as a SLAM
front end would; the medians of end-to-end and model-only fps are printed, each with its ratio to LiteRT's.
The default models are the shipped ones the README recommends. ``--publish DOC#NAME`` writes the table into
DOC's generated block NAME and keeps its data in docs/reports/data/NAME.json.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from navseg_keras.lite.cli import (
    add_publish_flag,
    add_threads_flag,
    check_publish_target,
    printed_from_kept_data,
    publish_table,
)

REPO = Path(__file__).resolve().parents[1]
SHARED_VIDEO = REPO.parent / "shared" / "videos" / "solidWhiteRight.mp4"
DEFAULT_MODELS = ("lraspp_minimalistic_general_int8", "lraspp_general_fp32", "navseg_general_int8")
NAMES = {"litert": "LiteRT", "openvino": "OpenVINO"}


def render(data):
    """The table of a run's kept data, Markdown."""
    backends = list(dict.fromkeys(r["backend"] for r in data["rows"]))
    state = "idle" if data["load"] == 0 else f"{data['load']} core{'s' if data['load'] > 1 else ''} kept busy"
    lines = [f"Printed by `{data['command']}` on {data['machine']}, {data['date']}: {data['video']} "
             f"({data['frames']} frames), {data['threads']} thread{'s' if data['threads'] > 1 else ''}, {state}, "
             f"median of {data['repeats']} alternated rounds ({', '.join(data['versions'])}); in brackets each "
             f"runtime's ratio to {NAMES[backends[0]]}'s:", "",
             "| model | " + " | ".join(f"{NAMES[b]} end-to-end fps" for b in backends) + " | "
             + " | ".join(f"{NAMES[b]} model-only fps" for b in backends) + " |",
             "|---|" + "---|" * (2 * len(backends))]
    for model in dict.fromkeys(r["model"] for r in data["rows"]):
        rows = {r["backend"]: r for r in data["rows"] if r["model"] == model}
        first = rows[backends[0]]
        cells = [f"{rows[b][key]:.1f} (x{rows[b][key] / first[key]:.2f})" for key in ("end_to_end_fps", "model_only_fps")
                 for b in backends]
        lines.append(f"| {model} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def measure(models, video, backends, threads, load, repeats):
    """The medians of each model's stream on each runtime, alternated, under ``load`` busy cores."""
    from navseg_keras.lite.video.runner import run_stream
    from navseg_keras.model_files import load_predictor
    from navseg_keras.timing import busy_cores

    rows = []
    for model in models:
        predictors = {b: load_predictor(model, threads, backend=b) for b in backends}
        runs = {b: [] for b in backends}
        with busy_cores(load):
            for _ in range(repeats):
                for backend, predictor in predictors.items():
                    runs[backend].append(run_stream(predictor, str(video)))
        for backend, summaries in runs.items():
            rows.append({"model": Path(model).stem, "backend": backend,
                         "end_to_end_fps": round(float(np.median([s["end_to_end_fps"] for s in summaries])), 2),
                         "model_only_fps": round(float(np.median([s["model_only_fps"] for s in summaries])), 2),
                         "frames": summaries[0]["frames_processed"]})
    return rows


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is run
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", help=".tflite files (default: the shipped "
                                                    + ", ".join(DEFAULT_MODELS) + ", read from saved_models)")
    parser.add_argument("--video", default=str(SHARED_VIDEO), help="the video streamed")
    add_threads_flag(parser)
    parser.add_argument("--load", type=int, default=1, metavar="N", help="cores kept busy while the streams run")
    parser.add_argument("--repeats", type=int, default=3, help="alternated rounds; medians are printed")
    add_publish_flag(parser, "docs/reports/onboard.md#stream_runtimes")
    args = parser.parse_args()
    check_publish_target(parser, args.publish)  # before the minutes of work, not after them
    if not Path(args.video).is_file():
        parser.error(f"--video {args.video}: not found (the shared video lives in ../shared/videos)")
    models = args.models or [str(REPO / "saved_models" / f"{m}.tflite") for m in DEFAULT_MODELS]
    missing = [m for m in models if not Path(m).is_file()]
    if missing:
        parser.error(f"--models: no {', '.join(missing)}")
    from importlib.metadata import version

    from navseg_keras.lite.core.machine import machine_line
    from navseg_keras.lite.runtime.backends import installed_backends

    backends = installed_backends()
    if len(backends) < 2:
        parser.error("only LiteRT is installed: pip install 'navseg-keras[openvino]' to compare the runtimes")
    rows = measure(models, args.video, backends, args.threads, args.load, args.repeats)
    packages = {"litert": "ai-edge-litert", "openvino": "openvino"}
    data = {"command": "python bench/stream_runtimes.py " + " ".join(sys.argv[1:]), "machine": machine_line(),
            "date": time.strftime("%Y-%m-%d"), "video": Path(args.video).name, "frames": rows[0]["frames"],
            "threads": args.threads, "load": args.load, "repeats": args.repeats,
            "versions": [f"{packages[b]} {version(packages[b])}" for b in backends], "rows": rows}
    publish_table(render, data, args.publish)


if __name__ == "__main__":
    main()
