"""Latency per frame at a camera's pace, against back to back: what a robot's frame loop sees.

    python bench/paced_latency.py [--frame-rates 30,15] [--frames 30] [--rounds 2] [--thread-counts 1,2]
                                  [--models A.tflite B.tflite ...] [--no-amx]
                                  [--publish docs/reports/latency.md#paced_latency]
    python bench/paced_latency.py --render-from docs/reports/data/paced_latency.json   # prints that table again

bench/latency.py and ``navseg_keras.profile`` run the models back to back, as benchmarks do. A
robot runs one model per camera frame and waits for the next frame in between. This script
times ``SegmentationRuntime.run`` per frame (default models: navseg-64 fp32 and int8 with the
paper's decoder and with the skip decoder, random weights, built as bench/latency.py builds
them):

- back to back;
- at each ``--fps``, sleeping until the next frame is due, so the CPU idles between frames as
  it does in a camera loop;
- at each ``--fps``, busy-waiting until then instead, so the CPU never idles: this separates
  what the idling costs from what the pacing does.

Each model runs ``--frames`` frames in each mode, in ``--rounds`` rounds that visit every
model and mode in turn, so the machine's drift falls on all of them alike. Prints p50 and p90
ms per frame and each paced p50's ratio to the back-to-back p50. ``--publish DOC#NAME`` writes the
p50s as a table into DOC's generated block NAME and keeps them in docs/reports/data/NAME.json.
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from navseg_keras.lite.cli import (
    add_publish_flag,
    check_publish_target,
    printed_from_kept_data,
    publish_table,
)

DEFAULT_FILES = ("navseg64_fp32", "navseg64_int8", "navseg64_skip_fp32", "navseg64_skip_int8")


def wait_until(deadline, idle):
    """Sleeps (``idle``) or busy-waits until ``deadline`` on the perf_counter clock."""
    if idle:
        remaining = deadline - time.perf_counter()
        if remaining > 0:
            time.sleep(remaining)
    else:
        while time.perf_counter() < deadline:
            pass


def run_frames(runtime, frame, count, fps=None, idle=True):
    """Milliseconds of ``count`` runs; with ``fps``, each run starts when its frame is due."""
    times = []
    start = time.perf_counter()
    for i in range(count):
        if fps:
            wait_until(start + i / fps, idle)
        begin = time.perf_counter()
        runtime.run(frame)
        times.append((time.perf_counter() - begin) * 1000)
    return times


def measure(paths, threads, fps_list, frames, rounds):
    """``{(path, mode): [ms, ...]}``; modes: ``"back to back"``, ``(fps, "sleep")``, ``(fps, "spin")``."""
    from navseg_keras.lite.runtime import SegmentationRuntime

    runtimes = {}
    for path in paths:
        runtime = SegmentationRuntime(path, num_threads=threads)
        frame = runtime.to_model_input(np.random.default_rng(0).uniform(size=(1, *runtime.input_size, 3)))
        run_frames(runtime, frame, 10)  # warm-up
        runtimes[path] = (runtime, frame)
    modes = ["back to back"] + [(fps, kind) for fps in fps_list for kind in ("sleep", "spin")]
    times = {(path, mode): [] for path in paths for mode in modes}
    for _ in range(rounds):
        for path, (runtime, frame) in runtimes.items():
            for mode in modes:
                if mode == "back to back":
                    times[path, mode] += run_frames(runtime, frame, frames)
                else:
                    fps, kind = mode
                    times[path, mode] += run_frames(runtime, frame, frames, fps, idle=kind == "sleep")
    return modes, times


def report(paths, threads, modes, times):
    from navseg_keras.lite.runtime import amx

    print(f"\n{threads} thread(s), XNNPACK on Intel AMX: {amx.amx_state()}; ms per frame, p50 / p90 "
          "(x paced p50 / back-to-back p50)")
    labels = ["back to back"] + [f"{fps:g} fps, {kind}" for fps, kind in modes[1:]]
    print(f"{'model':<22}" + "".join(f"{label:>26}" for label in labels))
    for path in paths:
        base = float(np.median(times[path, "back to back"]))
        cells = []
        for mode in modes:
            t = np.asarray(times[path, mode])
            p50, p90 = float(np.median(t)), float(np.percentile(t, 90))
            ratio = "" if mode == "back to back" else f" (x{p50 / base:.2f})"
            cells.append(f"{p50:.2f} / {p90:.2f}{ratio}")
        print(f"{Path(path).stem:<22}" + "".join(f"{cell:>26}" for cell in cells))


def mode_label(mode):
    return mode if mode == "back to back" else f"{mode[0]:g} fps, {mode[1]}"


def p50s(paths, threads, modes, times):
    """The kept data's rows: each model's p50 ms per frame in every mode."""
    return [{"model": Path(path).stem, "threads": threads,
             "p50_ms": {mode_label(m): round(float(np.median(times[path, m])), 3) for m in modes}} for path in paths]


def render(data):
    """The p50 table of a run's kept data, Markdown."""
    labels = list(data["rows"][0]["p50_ms"])
    lines = [f"Printed by `{data['command']}` on {data['machine']}, {data['date']} (random weights; p50 ms per frame "
             f"over {data['rounds']} rounds of {data['frames']} frames; XNNPACK on Intel AMX: {data['amx']}; sleep: "
             "the loop sleeps until the frame is due, spin: it busy-waits):", "",
             "| model | threads | " + " | ".join(labels) + " |", "|---|---|" + "---|" * len(labels)]
    for row in data["rows"]:
        base = row["p50_ms"]["back to back"]
        cells = [f"{v:.2f}" if k == "back to back" else f"{v:.2f} (x{v / base:.2f})" for k, v in row["p50_ms"].items()]
        lines.append(f"| {row['model']} | {row['threads']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is run
        return
    from navseg_keras.lite.cli import (
        add_no_amx_flag,
        add_thread_counts_flags,
        apply_no_amx_flag,
        thread_counts,
    )

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frame-rates", default="30,15", help="comma-separated camera frame rates to pace at")
    parser.add_argument("--frames", type=int, default=30, help="frames per model, mode and round")
    parser.add_argument("--rounds", type=int, default=2, help="alternated rounds; medians are printed")
    add_thread_counts_flags(parser, default="1,2")
    parser.add_argument("--models", nargs="+", help=".tflite files (default: navseg-64 as bench/latency.py builds it)")
    add_no_amx_flag(parser)
    add_publish_flag(parser, "docs/reports/latency.md#paced_latency")
    args = parser.parse_args()
    check_publish_target(parser, args.publish)  # before the minutes of work, not after them
    apply_no_amx_flag(args)
    fps_list = [float(f) for f in args.frame_rates.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        if args.models:
            paths = args.models
        else:
            from navseg_keras.timing import build_random_models

            paths = [p for p in build_random_models(tmp, (256, 512)) if p.stem in DEFAULT_FILES]
        rows = []
        for threads in thread_counts(args):
            modes, times = measure(paths, threads, fps_list, args.frames, args.rounds)
            report(paths, threads, modes, times)
            rows += p50s(paths, threads, modes, times)
    if args.publish:
        from navseg_keras.lite.core.machine import machine_line
        from navseg_keras.lite.runtime import amx

        data = {"command": "python bench/paced_latency.py " + " ".join(sys.argv[1:]), "machine": machine_line(),
                "date": time.strftime("%Y-%m-%d"), "amx": amx.amx_state(), "frames": args.frames,
                "rounds": args.rounds, "rows": rows}
        publish_table(render, data, args.publish)


if __name__ == "__main__":
    main()
