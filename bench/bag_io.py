"""What bag I/O costs navseg-bag at model speed: the model alone against the whole bag run, in one process.

    python bench/bag_io.py [--model saved_models/navseg_general_int8.tflite]
                           [--video ../shared/videos/solidWhiteRight.mp4] [--frames 100] [--threads 2]

The real video's first ``--frames`` frames are written as a ROS 2 bag (MCAP) twice: as JPEG
``CompressedImage`` messages (what a camera driver records) and as raw ``bgr8`` ``Image``
messages. For each, it times the model alone on the decoded frames (the predictor, the
free-space boundary and the overlay: what segmenting costs) and then ``navseg-bag``'s engine
(:func:`navseg_keras.lite.ros.bagrun.run_bag`) on the bag, alternating the two ``--rounds`` times, and
prints the median ms per frame, the median of the rounds' ratios, the share of the bag run's
time beyond segmenting and the time the reader and writer threads spend per frame. The target: bag I/O at most 10% of the time at model speed.
"""

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
TARGET_SHARE = 0.10


def video_frames(path, count):
    capture = cv2.VideoCapture(str(path))
    for _ in range(count):
        ok, frame = capture.read()
        if not ok:
            break
        yield frame
    capture.release()


def main():
    from navseg_keras.lite.freespace import freespace_boundary
    from navseg_keras.lite.machine import machine_line
    from navseg_keras.lite.overlay import draw_overlay
    from navseg_keras.lite.ros.bagrun import run_bag
    from navseg_keras.lite.ros.rosbag import write_image_bag
    from navseg_keras.predictors import load_predictor

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=str(REPO / "saved_models" / "navseg_general_int8.tflite"))
    parser.add_argument("--video", default=str(REPO.parent / "shared" / "videos" / "solidWhiteRight.mp4"))
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    if not Path(args.video).exists():
        parser.error(f"--video {args.video}: no such file (it ships in ../shared beside the checkout)")
    predictor = load_predictor(args.model, args.threads, backend="litert", announce=False)
    frames = list(video_frames(args.video, args.frames))
    height, width = frames[0].shape[:2]
    print(f"machine: {machine_line()}; model {Path(args.model).name} on {predictor.kind}, {args.threads} threads; "
          f"{len(frames)} frames of {Path(args.video).name} at {width}x{height}")
    work = Path(tempfile.mkdtemp(prefix="bag_io_"))
    failed = False
    try:
        for encoding in ("jpeg", "bgr8"):
            bag = work / f"in_{encoding}"
            write_image_bag(bag, frames, "/camera/image_raw", "mcap", encoding)
            model_ms, bag_ms, io_ms = [], [], []
            for round_ in range(args.rounds):
                start = time.perf_counter()
                for frame in frames:
                    mask = predictor.predict(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)).mask
                    draw_overlay(frame, mask, freespace_boundary(mask))
                model_ms.append(1000 * (time.perf_counter() - start) / len(frames))
                out = work / f"out_{encoding}_{round_}"
                start = time.perf_counter()
                summary = run_bag(predictor, bag, "/camera/image_raw", out)
                io_ms.append(summary["io_ms_per_frame"])
                bag_ms.append(1000 * (time.perf_counter() - start) / len(frames))
                shutil.rmtree(out)
            # each round's two runs are neighbours in time: the median of their ratios resists a noisy host
            ratio = float(np.median([b / m for b, m in zip(bag_ms, model_ms, strict=True)]))
            model, whole = float(np.median(model_ms)), float(np.median(bag_ms))
            share = max(0.0, 1 - 1 / ratio)
            verdict = "met" if share <= TARGET_SHARE else "missed"
            failed |= share > TARGET_SHARE
            print(f"{encoding:>5} input: model alone {model:6.2f} ms/frame, navseg-bag {whole:6.2f} ms/frame "
                  f"(x{ratio:.3f}, the median of {args.rounds} rounds' ratios); bag I/O {100 * share:.1f}% of the "
                  f"time (target <= {100 * TARGET_SHARE:.0f}%: {verdict}); the reader and writer threads busy "
                  f"{float(np.median(io_ms)):.2f} ms/frame")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
