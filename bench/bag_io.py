"""What bag I/O costs navseg-bag at model speed: the model alone against the whole bag run, in one process.

    python bench/bag_io.py [--models saved_models/lraspp_general_fp32.tflite saved_models/navseg_general_int8.tflite]
                           [--video ../shared/videos/solidWhiteRight.mp4] [--frames 100] [--threads 2] [--rounds 5]

The real video's first ``--frames`` frames are written as a ROS 2 bag (MCAP) twice: as JPEG
``CompressedImage`` messages (what a camera driver records) and as raw ``bgr8`` ``Image``
messages. For each model and input, it times the model alone on the preprocessed frames (the
network and its ground probability: the model thread's work) and then ``navseg-bag``'s engine
(:func:`navseg_keras.lite.ros.bagrun.run_bag`) on the bag, with the overlay topic and without it
(``--no-overlay``), alternating them ``--rounds`` times, and prints the median ms per frame, the
median of the rounds' ratios and the share of the bag run's time beyond the model: reading,
decoding, encoding and writing. Targets: at most 15% at LR-ASPP's speed, 5% at navseg_general's.
"""

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from navseg_keras.lite.cli import add_report_flags, add_threads_flag, report_data_to_render
from navseg_keras.lite.core.outputs import publish_report

REPO = Path(__file__).resolve().parents[1]
TARGETS = {"lraspp_general": 0.15, "navseg_general": 0.05}  # by the model file's name; others are reported only


def video_frames(path, count):
    capture = cv2.VideoCapture(str(path))
    for _ in range(count):
        ok, frame = capture.read()
        if not ok:
            break
        yield frame
    capture.release()


def main():
    from navseg_keras.lite.core.machine import machine_line
    from navseg_keras.lite.ros.bagrun import run_bag
    from navseg_keras.lite.ros.rosbag import write_image_bag
    from navseg_keras.model_files import load_predictor

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=[str(REPO / "saved_models" / f"{m}.tflite")
                                                        for m in ("lraspp_general_fp32", "navseg_general_int8")],
                        help=".tflite files, each timed alone and in navseg-bag")
    parser.add_argument("--video", default=str(REPO.parent / "shared" / "videos" / "solidWhiteRight.mp4"),
                        help="the video whose frames make the input bags")
    parser.add_argument("--frames", type=int, default=100, help="frames of the video in each bag")
    add_threads_flag(parser)
    parser.add_argument("--rounds", type=int, default=5, help="alternated rounds; medians are printed")
    add_report_flags(parser, "docs/reports/bag_io.md")
    args = parser.parse_args()
    kept = report_data_to_render(args, parser)
    if kept is not None:
        Path(args.report).write_text(markdown(kept["rows"], kept["setting"], kept["command"]))
        return 0
    if not Path(args.video).exists():
        parser.error(f"--video {args.video}: no such file (it ships in ../shared beside the checkout)")
    frames = list(video_frames(args.video, args.frames))
    height, width = frames[0].shape[:2]
    setting = (f"{machine_line()}; {args.threads} threads, LiteRT; {len(frames)} frames of "
               f"{Path(args.video).name} at {width}x{height}; median of {args.rounds} rounds")
    print(f"machine: {setting}")
    rows = []
    work = Path(tempfile.mkdtemp(prefix="bag_io_"))
    failed = False
    try:
        bags = {}
        for encoding in ("jpeg", "bgr8"):
            bags[encoding] = work / f"in_{encoding}"
            write_image_bag(bags[encoding], frames, "/camera/image_raw", "mcap", encoding)
        for model in args.models:
            predictor = load_predictor(model, args.threads, backend="litert", announce=False)
            batches = [predictor.preprocess(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)) for frame in frames]
            target = next((t for name, t in TARGETS.items() if Path(model).stem.startswith(name)), None)
            print(f"{Path(model).name} ({predictor.kind}):")
            for encoding, bag in bags.items():
                model_ms, bag_ms = [], {True: [], False: []}
                for round_ in range(args.rounds):
                    start = time.perf_counter()
                    for batch in batches:
                        predictor.ground_probability(batch)
                    model_ms.append(1000 * (time.perf_counter() - start) / len(frames))
                    for overlay in (True, False):
                        out = work / f"out_{encoding}_{round_}_{overlay}"
                        start = time.perf_counter()
                        run_bag(predictor, bag, "/camera/image_raw", out, overlay=overlay)
                        bag_ms[overlay].append(1000 * (time.perf_counter() - start) / len(frames))
                        shutil.rmtree(out)
                for overlay in (True, False):
                    # each round's runs are neighbours in time: the median of their ratios resists a noisy host
                    ratio = float(np.median([b / m for b, m in zip(bag_ms[overlay], model_ms, strict=True)]))
                    share = max(0.0, 1 - 1 / ratio)
                    verdict = "" if target is None else \
                        f" (target <= {100 * target:.0f}%: {'met' if share <= target else 'missed'})"
                    failed |= target is not None and share > target
                    rows.append((Path(model).name, float(np.median(model_ms)), encoding, overlay,
                                 float(np.median(bag_ms[overlay])), share, target))
                    print(f"  {encoding:>5} input, {'with' if overlay else 'without'} the overlay topic: model alone "
                          f"{float(np.median(model_ms)):6.2f} ms/frame, navseg-bag {float(np.median(bag_ms[overlay])):6.2f} "
                          f"ms/frame (x{ratio:.3f}); bag I/O {100 * share:.1f}% of the time{verdict}")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if args.report:
        command = "python bench/bag_io.py " + " ".join(sys.argv[1:])
        publish_report(args.report, markdown(rows, setting, command), {"rows": rows, "setting": setting, "command": command})
    return 1 if failed else 0


def markdown(rows, setting, command):
    lines = ["# Bag I/O at model speed", "",
             "What it shows: how much of `navseg-bag`'s time goes to reading, decoding, encoding and writing the",
             "bag rather than to the model (the network and its ground probability), with the overlay topic and",
             "without it (`--no-overlay`). Targets: at most 15% at LR-ASPP's speed, 5% at navseg_general's.",
             "Written by", "", f"    {command}", "", f"{setting}. JPEG `CompressedImage` and raw bgr8 `Image` input "
             "bags (MCAP); the model alone and the bag runs alternate in one process.", "",
             "| model | model alone (ms/frame) | input | overlay topic | navseg-bag (ms/frame) | bag I/O share | target |",
             "|---|---|---|---|---|---|---|"]
    for model, alone, encoding, overlay, whole, share, target in rows:
        lines.append(f"| {model} | {alone:.2f} | {encoding} | {'yes' if overlay else 'no'} | {whole:.2f} | "
                     f"{100 * share:.1f}% | {'' if target is None else f'{100 * target:.0f}%'} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
