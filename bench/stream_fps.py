"""The stream against the model it runs: model-only fps, end-to-end fps per output set, latency.

    python bench/stream_fps.py [--models A.tflite B.tflite] [--video ../shared/videos/solidWhiteRight.mp4]
                               [--threads 2] [--rounds 3] [--load 1]
    python bench/stream_fps.py --codecs          # the overlay video's encoders, at the frame's and the model's size
    python bench/stream_fps.py --footprint [--model M.tflite --keras M.keras]

For each model (default: the shipped models the README recommends, and navseg_general), in one
process, LiteRT: the model alone on one preprocessed frame (fps and p50 ms), then ``navseg stream``'s
engine over the whole video for each output set: free space; + the scan (the shared video's camera,
docs/examples/solidWhiteRight_camera.yaml); + mask PNGs; + the overlay video at the frame's size and
at the model's; + the ROS 2 messages serialized (what the Zenoh node publishes, without a network).
``--rounds`` rounds alternate model-only and stream runs, so drift falls on both; medians are
printed, with each output set's ratio to model-only fps (targets: >= 0.90 free space and scan, >= 0.70
with the video) and the stages. Then ``--realtime`` latency: the video paced at its frame rate with
``--load`` cores kept busy as SLAM would keep them: camera-to-mask p50 / p99 against the target, two
model runs (p50, measured under the same load) plus one frame interval. Decoding alone is timed too:
it bounds what the stream can reach on two cores.
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from navseg_keras.lite.cli import add_report_flags, add_threads_flag, report_data_to_render
from navseg_keras.lite.core.outputs import publish_report
from navseg_keras.lite.video.engine import Sink

REPO = Path(__file__).resolve().parents[1]
SHARED_VIDEO = REPO.parent / "shared" / "videos" / "solidWhiteRight.mp4"
CAMERA = REPO / "docs" / "examples" / "solidWhiteRight_camera.yaml"
DEFAULT_MODELS = ("lraspp_minimalistic_general_int8", "lraspp_general_fp32", "navseg_general_int8",
                  "navseg_pruned_int8")
OUTPUT_SETS = ("free space", "+ scan", "+ masks", "+ video", "+ video at model size", "+ ROS 2 messages")
TARGETS = {"free space": 0.90, "+ scan": 0.90, "+ video": 0.70, "+ video at model size": 0.70}


class Ros2Messages(Sink):
    """A sink that builds and serializes every topic the Zenoh node publishes, dropping what it
    cannot keep up with (the node keeps the newest): the node's cost without the network."""

    name, policy = "ros2", "drop"

    def __init__(self):
        from navseg_keras.lite.ros.rosbag import output_typestore

        self.store = output_typestore()
        header, stamp = self.store.types["std_msgs/msg/Header"], self.store.types["builtin_interfaces/msg/Time"]
        self.header = header(stamp=stamp(sec=0, nanosec=0), frame_id="camera")
        self.bytes = 0

    def write(self, result):
        from navseg_keras.lite.ros.topics import frame_messages

        for _, data in frame_messages(result.frame_bgr, result.mask(), result.boundary, self.header, self.store,
                                      result.confidence, result.ground, ground_fraction=result.ground_fraction):
            self.bytes += len(data)


def stream_once(predictor, video, outputs, folder, realtime=False, fps=None):
    from navseg_keras.lite.scan import GroundScanner, load_camera
    from navseg_keras.lite.video.runner import run_stream
    from navseg_keras.lite.video.sources import open_source, paced

    folder = Path(tempfile.mkdtemp(dir=folder))
    kwargs = {"freespace": folder / "freespace.jsonl"}
    if outputs == "+ scan":
        kwargs.update(scanner=GroundScanner(load_camera(CAMERA)), scan=folder / "scan.jsonl")
    elif outputs == "+ masks":
        kwargs["masks_dir"] = folder / "masks"
        kwargs["masks_dir"].mkdir()
    elif outputs.startswith("+ video"):
        kwargs.update(output=folder / "overlay.mkv", video_size="model" if "model" in outputs else None)
    elif outputs == "+ ROS 2 messages":
        kwargs["sinks"] = [Ros2Messages()]
    source = paced(open_source(str(video)), fps) if fps else str(video)
    return run_stream(predictor, source, realtime=realtime, **kwargs)


def model_only(predictor, frame, count):
    batch = predictor.preprocess(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
    for _ in range(10):
        predictor.logits(batch)
    times = []
    for _ in range(count):
        start = time.perf_counter()
        predictor.logits(batch)
        times.append(time.perf_counter() - start)
    return 1.0 / float(np.mean(times)), 1000 * float(np.median(times))


def decode_only(video):
    capture, frames, image = cv2.VideoCapture(str(video)), 0, None
    start = time.process_time()
    while True:
        ok, image = capture.read(image)
        if not ok:
            break
        frames += 1
    return 1000 * (time.process_time() - start) / max(frames, 1)


def table(models, video, threads, rounds, load):
    """Measures every model and output set; prints each line as it comes; returns the report's data."""
    from navseg_keras.lite.core.machine import machine_line
    from navseg_keras.model_files import load_predictor
    from navseg_keras.timing import busy_cores

    capture = cv2.VideoCapture(str(video))
    ok, frame = capture.read()
    fps = capture.get(cv2.CAP_PROP_FPS) or 25.0
    count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) or 200
    decode_ms = decode_only(video)
    report = {"machine": machine_line(), "video": Path(video).name, "size": f"{frame.shape[1]}x{frame.shape[0]}",
              "frames": count, "fps": fps, "decode_ms": round(decode_ms, 2), "threads": threads, "rounds": rounds,
              "load": load, "models": []}
    print(f"{report['machine']}; {report['video']}: {report['size']}, {count} frames at {fps:g} fps; decoding alone "
          f"{decode_ms:.2f} ms of CPU a frame; {threads} threads, LiteRT, median of {rounds} alternated rounds\n")
    with tempfile.TemporaryDirectory() as tmp:
        for model in models:
            predictor = load_predictor(model, threads, backend="litert", announce=False)
            alone, runs = [], {name: [] for name in OUTPUT_SETS}
            for _ in range(rounds):
                alone.append(model_only(predictor, frame, count))
                for name in OUTPUT_SETS:
                    runs[name].append(stream_once(predictor, video, name, tmp))
            fps_alone = float(np.median([a[0] for a in alone]))
            p50 = float(np.median([a[1] for a in alone]))
            # two cores at best share the decoder's CPU time with the model: the most the ratio can reach
            ceiling = (1000 / fps_alone) / (1000 / fps_alone + decode_ms / 2)
            row = {"model": Path(model).name, "model_only_fps": round(fps_alone, 1), "p50_ms": round(p50, 2),
                   "ceiling": round(ceiling, 3), "outputs": []}
            print(f"{row['model']}: model only {fps_alone:.1f} fps (p50 {p50:.2f} ms); with decoding's CPU time "
                  f"shared across two cores the ratio can reach at most x{ceiling:.2f}")
            for name in OUTPUT_SETS:
                summary = sorted(runs[name], key=lambda s: s["end_to_end_fps"])[len(runs[name]) // 2]
                ratio = summary["end_to_end_fps"] / fps_alone
                target = TARGETS.get(name)
                stages = {stage: v["mean_ms"] for stage, v in summary["stages"].items()}
                sinks = {sink: v["ms_per_frame"] for sink, v in summary["sinks"].items() if v["ms_per_frame"] is not None}
                dropped = sum(v["dropped"] for v in summary["sinks"].values())
                verdict = "" if target is None else f" (target {target:.2f}: {'met' if ratio >= target else 'missed'})"
                print(f"  {name:<22} {summary['end_to_end_fps']:7.1f} fps  x{ratio:.2f}{verdict}; ms: "
                      + ", ".join(f"{k} {v:.2f}" for k, v in stages.items()) + "; sinks (own threads): "
                      + ", ".join(f"{k} {v:.2f}" for k, v in sinks.items()) + (f"; {dropped} dropped" if dropped else ""))
                row["outputs"].append({"outputs": name, "fps": summary["end_to_end_fps"], "ratio": round(ratio, 3),
                                       "target": target, "stages": stages, "sinks": sinks, "dropped": dropped})
            with busy_cores(load):
                _, p50_loaded = model_only(predictor, frame, count)
                live = stream_once(predictor, video, "free space", tmp, realtime=True, fps=fps)
            bound = 2 * p50_loaded + 1000 / fps
            row["realtime"] = {"p50_ms": live["latency_ms"]["p50"], "p99_ms": live["latency_ms"]["p99"],
                               "model_p50_loaded_ms": round(p50_loaded, 2), "bound_ms": round(bound, 1),
                               "segmented": live["frames_processed"], "dropped": live["frames_dropped"]}
            print(f"  --realtime at {fps:g} fps, {load} core(s) busy: camera-to-mask p50 {live['latency_ms']['p50']:.1f} "
                  f"ms, p99 {live['latency_ms']['p99']:.1f} ms; target <= 2 x {p50_loaded:.2f} + {1000 / fps:.0f} = "
                  f"{bound:.1f} ms: {'met' if live['latency_ms']['p99'] <= bound else 'missed'}; "
                  f"{live['frames_processed']} segmented, {live['frames_dropped']} dropped\n")
            report["models"].append(row)
    return report


def markdown(report, command):
    """docs/reports/stream.md from :func:`table`'s data."""
    lines = ["# The stream at model speed", "",
             "What it shows: how close `navseg stream` comes to the model it runs, per output set, and its",
             "camera-to-mask latency in `--realtime` mode beside a busy core. Written by", "", f"    {command}", "",
             f"{report['machine']}; {report['video']} ({report['size']}, {report['frames']} frames at "
             f"{report['fps']:g} fps); {report['threads']} threads, LiteRT; the median of {report['rounds']} rounds "
             "that alternate the model alone (one preprocessed frame, back to back) and the stream over the whole "
             "video. The ratio is end-to-end fps over model-only fps.", "",
             "| model | model only (fps) | " + " | ".join(OUTPUT_SETS) + " |",
             "|---|---|" + "---|" * len(OUTPUT_SETS)]
    for row in report["models"]:
        cells = [f"{o['fps']:.1f} (x{o['ratio']:.2f})" for o in row["outputs"]]
        lines.append(f"| {row['model']} | {row['model_only_fps']:.1f} | " + " | ".join(cells) + " |")
    lines += ["", "Targets: x0.90 with free space (and the scan), x0.70 with the overlay video. Decoding the video "
              f"alone takes {report['decode_ms']:.2f} ms of CPU a frame; shared perfectly across the two cores it "
              "leaves each model at most this ratio, before any other work:", "",
              "| model | ceiling | free space reached |", "|---|---|---|"]
    for row in report["models"]:
        lines.append(f"| {row['model']} | x{row['ceiling']:.2f} | x{row['outputs'][0]['ratio']:.2f} |")
    lines += ["", "Stages of each run (ms a frame, mean; decode and preprocess in the reader's thread, inference "
              "and postprocess in the model's, each sink in its own):", "",
              "| model | outputs | decode | preprocess | inference | postprocess | sinks |", "|---|---|---|---|---|---|---|"]
    for row in report["models"]:
        for o in row["outputs"]:
            stages, sinks = o["stages"], ", ".join(f"{k} {v:.2f}" for k, v in o["sinks"].items())
            lines.append(f"| {row['model']} | {o['outputs']} | {stages['decode']:.2f} | {stages['preprocess']:.2f} | "
                         f"{stages['inference']:.2f} | {stages['postprocess']:.2f} | {sinks} |")
    lines += ["", f"`--realtime`, the video paced at {report['fps']:g} fps, {report['load']} core(s) kept busy as SLAM "
              "would keep them; the target is two model runs (p50 under the same load) plus one frame interval:", "",
              "| model | latency p50 (ms) | p99 (ms) | target (ms) | frames segmented | dropped |", "|---|---|---|---|---|---|"]
    for row in report["models"]:
        live = row["realtime"]
        lines.append(f"| {row['model']} | {live['p50_ms']:.1f} | {live['p99_ms']:.1f} | {live['bound_ms']:.1f} | "
                     f"{live['segmented']} | {live['dropped']} |")
    return "\n".join(lines) + "\n"


PROBE = """
import json, sys, time
start = time.perf_counter()
from navseg_keras.timing import own_peak_rss_kb
from navseg_keras.lite.video.runner import run_stream
from navseg_keras.model_files import load_predictor
predictor = load_predictor(sys.argv[1], 2)
summary = run_stream(predictor, sys.argv[2], max_frames=int(sys.argv[3]))
print(json.dumps({"first_frame_s": round(time.perf_counter() - start - (summary["frames_processed"] - 1)
                  / max(summary["end_to_end_fps"], 1e-9), 3),
                  "tensorflow_imported": "tensorflow" in sys.modules,
                  "peak_rss_mb": round(own_peak_rss_kb() / 1024, 1)}))
"""


def footprint(model, keras_model, video, frames=20):
    """Time to the first frame and peak memory of the .tflite path against the .keras one, each in a
    fresh process."""
    rows = []
    for name, path in (("tflite", model), ("keras", keras_model)):
        if path is None:
            continue
        result = subprocess.run([sys.executable, "-c", PROBE, str(path), str(video), str(frames)], cwd=REPO,
                                capture_output=True, text=True, timeout=600)
        if result.returncode != 0:
            raise SystemExit(result.stderr[-2000:])
        row = json.loads(result.stdout.strip().splitlines()[-1])
        rows.append(row)
        print(f"{name:>6}: first frame after {row['first_frame_s']} s, peak RSS {row['peak_rss_mb']} MB, "
              f"TensorFlow imported: {row['tensorflow_imported']}")
    if len(rows) == 2:
        print(f"tflite / keras: start-up {rows[0]['first_frame_s'] / rows[1]['first_frame_s']:.3f}, "
              f"memory {rows[0]['peak_rss_mb'] / rows[1]['peak_rss_mb']:.3f}")


def codecs(video, model_size=(256, 512), count=100):
    """ms a frame to encode the video's first ``count`` frames with each of OpenCV's encoders, at the
    frame's size and at the model's."""
    from navseg_keras.lite.video.sinks import VIDEO_CODECS

    capture, frames = cv2.VideoCapture(str(video)), []
    while len(frames) < count:
        ok, image = capture.read()
        if not ok:
            break
        frames.append(image)
    sizes = {"frame": frames[0].shape[:2], "model": model_size}
    with tempfile.TemporaryDirectory() as tmp:
        for codec, fourcc in VIDEO_CODECS.items():
            cells = []
            for label, (height, width) in sizes.items():
                images = [cv2.resize(f, (width, height)) for f in frames]
                path = Path(tmp) / f"{codec}_{label}.mkv"
                writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 25.0, (width, height))
                start = time.perf_counter()
                for image in images:
                    writer.write(image)
                writer.release()
                ms = 1000 * (time.perf_counter() - start) / len(images)
                cells.append(f"{label} {width}x{height}: {ms:5.2f} ms, {path.stat().st_size / len(images) / 1024:5.1f} KB")
            print(f"{codec:<5} " + "; ".join(cells))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--video", default=str(SHARED_VIDEO), help="the video streamed")
    parser.add_argument("--models", nargs="+", help=".tflite files (default: " + ", ".join(DEFAULT_MODELS) + ")")
    add_threads_flag(parser)
    parser.add_argument("--rounds", type=int, default=3, help="alternated rounds; medians are printed")
    parser.add_argument("--load", type=int, default=1, metavar="N", help="cores kept busy in the --realtime run")
    add_report_flags(parser, "docs/reports/stream.md")
    parser.add_argument("--codecs", action="store_true", help="time the overlay video's encoders instead")
    parser.add_argument("--footprint", action="store_true", help="start-up time and memory, .tflite against .keras")
    parser.add_argument("--model", default=str(REPO / "saved_models" / "navseg_general_int8.tflite"),
                        help="with --footprint")
    parser.add_argument("--keras", default=str(REPO / "saved_models" / "navseg_general.keras"), help="with --footprint")
    args = parser.parse_args()
    kept = report_data_to_render(args, parser)
    if kept is not None:
        Path(args.report).write_text(markdown(kept["report"], kept["command"]))
        return
    if not Path(args.video).exists():
        raise SystemExit(f"--video {args.video}: not found (the shared video lives in ../shared/videos)")
    if args.codecs:
        return codecs(args.video)
    if args.footprint:
        return footprint(args.model, args.keras, args.video)
    models = args.models if args.models else [str(REPO / "saved_models" / f"{m}.tflite")
                                                          for m in DEFAULT_MODELS]
    report = table(models, args.video, args.threads, args.rounds, args.load)
    if args.report:
        command = "python bench/stream_fps.py " + " ".join(sys.argv[1:])
        publish_report(args.report, markdown(report, command), {"report": report, "command": command})


if __name__ == "__main__":
    main()
