"""Hours on a robot, in minutes: the stream on a looped real video at a camera's pace, beside a busy core.

    python bench/soak.py [--model saved_models/navseg_general_int8.tflite] [--minutes 30]
                         [--video ../shared/videos/solidWhiteRight.mp4] [--fps 10] [--threads 1]
                         [--busy-cores 1] [--interval 60] [--no-pin] [--out runs/soak]
                         [--report docs/reports/soak.md]
    python bench/soak.py --render-from docs/reports/data/soak.json --report docs/reports/soak.md

``navseg_keras.lite.video.runner.run_stream`` runs as ``navseg-stream --realtime`` runs it, writing the
free-space lines, on a camera made of the video: decoded again on every loop (the decoder is
part of what is soaked) and delivered at ``--fps``, so frames that arrive while the model is
busy are dropped by the stream's realtime policy and counted. The stream keeps the newest frame
only (a queue of one), as a robot's planner wants. ``--busy-cores`` processes spin beside it, as
SLAM would. Every ``--interval`` seconds it logs resident memory, open file descriptors,
threads, the frames delivered, processed, dropped and bad, and the latency percentiles (frame
delivered to mask ready) of that interval, to DIR/soak.csv and DIR/soak.png; DIR/soak.json
holds the targets and whether each was met:

- resident memory grows by at most 5% from the first minute's sample to the last;
- file descriptors and threads stay constant after the first minute;
- p99 latency within 1.5x of p50 over the run;
- every frame the camera delivered is processed, dropped by the realtime policy, or bad, and
  counted as such: none lost.

Prints the CPU, a row per sample and the verdicts; exits 1 when a target is missed.
"""

import argparse
import json
import multiprocessing
import os
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_MODEL = REPO / "saved_models" / "navseg_general_int8.tflite"
DEFAULT_VIDEO = REPO.parent / "shared" / "videos" / "solidWhiteRight.mp4"
MEMORY_GROWTH_LIMIT = 0.05
TAIL_RATIO_LIMIT = 1.5
COLUMNS = ("minute", "rss_mb", "fds", "threads", "delivered", "processed", "dropped", "bad",
           "latency_p50_ms", "latency_p99_ms", "inference_p50_ms")


def process_status():
    """Resident memory in MB, open file descriptors and OS threads of this process (Linux /proc)."""
    fields = {}
    with open("/proc/self/status") as status:
        for line in status:
            key, _, value = line.partition(":")
            fields[key] = value.split()
    return int(fields["VmRSS"][0]) / 1024.0, len(os.listdir("/proc/self/fd")), int(fields["Threads"][0])


def spin(stop, core=None):
    """A busy core: pure Python arithmetic until ``stop`` is set (pinned to ``core`` if given)."""
    if core is not None:
        os.sched_setaffinity(0, {core})
    while not stop.is_set():
        total = 0
        for i in range(200_000):
            total += i


class LoopedCamera:
    """Frames of ``video`` looped for ``seconds``, each delivered when due at ``fps`` (a late one at once)."""

    def __init__(self, video, fps, seconds):
        self.video, self.fps, self.seconds = str(video), fps, seconds
        self.delivered = 0
        self.loops = 0

    def __iter__(self):
        import cv2

        start = time.perf_counter()
        while True:
            capture = cv2.VideoCapture(self.video)
            if not capture.isOpened():
                raise SystemExit(f"error: --video {self.video}: OpenCV cannot open it")
            try:
                while True:
                    ok, frame = capture.read()
                    if not ok:
                        break
                    due = start + self.delivered / self.fps
                    if due - start >= self.seconds:
                        return
                    wait = due - time.perf_counter()
                    if wait > 0:
                        time.sleep(wait)
                    self.delivered += 1
                    yield frame
            finally:
                capture.release()
            self.loops += 1


class Monitor(threading.Thread):
    """Samples the process and the stream's counts every ``interval`` seconds (and once at the end)."""

    def __init__(self, stats, camera, interval):
        super().__init__(daemon=True)
        self.stats, self.camera, self.interval = stats, camera, interval
        self.rows, self.started = [], time.perf_counter()
        self.done = threading.Event()
        self._latency_seen = self._inference_seen = 0
        self.latencies = []  # every frame's latency, a float32 array per interval: the run's percentiles

    def run(self):
        self.sample()
        while not self.done.wait(self.interval):
            self.sample()

    def sample(self):
        rss, fds, threads = process_status()
        latency, inference = self.stats.latency_ms, self.stats.stage_ms["inference"]
        recent = latency.recent(newest=latency.count - self._latency_seen)
        recent_inference = inference.recent(newest=inference.count - self._inference_seen)
        self._latency_seen, self._inference_seen = latency.count, inference.count
        self.latencies.append(np.asarray(recent, np.float32))

        def percentile(values, q):
            return round(float(np.percentile(values, q)), 2) if values else None

        self.rows.append({
            "minute": round((time.perf_counter() - self.started) / 60.0, 2), "rss_mb": round(rss, 1),
            "fds": fds, "threads": threads, "delivered": self.camera.delivered,
            "processed": self.stats.frames_processed, "dropped": self.stats.dropped_frames,
            "bad": self.stats.bad_frames, "latency_p50_ms": percentile(recent, 50),
            "latency_p99_ms": percentile(recent, 99), "inference_p50_ms": percentile(recent_inference, 50)})
        row = self.rows[-1]
        print("  ".join(f"{key} {row[key]}" for key in COLUMNS), flush=True)


def verdicts(rows, latencies, summary, camera):
    """``{target: (value, limit, met)}`` for the soak's targets; ``latencies``: every frame's, in ms."""
    after_first = [row for row in rows if row["minute"] >= 1.0] or rows[-1:]
    base = after_first[0]
    growth = (rows[-1]["rss_mb"] - base["rss_mb"]) / base["rss_mb"]
    slope = (np.polyfit([r["minute"] for r in after_first], [r["rss_mb"] for r in after_first], 1)[0] * 60
             if len(after_first) > 1 else 0.0)
    p50, p99 = float(np.percentile(latencies, 50)), float(np.percentile(latencies, 99))
    accounted = summary["frames_processed"] + summary["frames_dropped"] + summary["bad_frames_skipped"]
    lost = camera.delivered - accounted
    return {
        "resident memory growth after the first minute": (round(float(growth), 4), MEMORY_GROWTH_LIMIT,
                                                          growth <= MEMORY_GROWTH_LIMIT),
        "resident memory slope after the first minute, MB per hour (reported)": (round(float(slope), 2), None, True),
        "distinct fd counts after the first minute": (len({row["fds"] for row in after_first}), 1,
                                                      len({row["fds"] for row in after_first}) == 1),
        "distinct thread counts after the first minute": (len({row["threads"] for row in after_first}), 1,
                                                          len({row["threads"] for row in after_first}) == 1),
        "p99 / p50 latency": (round(p99 / p50, 3), TAIL_RATIO_LIMIT, p99 / p50 <= TAIL_RATIO_LIMIT),
        "frames delivered but not accounted for": (lost, 0, lost == 0 and summary["frames_read"] == camera.delivered),
    }


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    minutes = [row["minute"] for row in rows]
    figure, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    axes[0, 0].plot(minutes, [row["rss_mb"] for row in rows], marker="o")
    axes[0, 0].set_ylabel("resident memory (MB)")
    axes[0, 1].plot(minutes, [row["fds"] for row in rows], marker="o", label="file descriptors")
    axes[0, 1].plot(minutes, [row["threads"] for row in rows], marker="s", label="threads")
    axes[0, 1].legend()
    for key in ("latency_p50_ms", "latency_p99_ms", "inference_p50_ms"):
        axes[1, 0].plot(minutes, [row[key] for row in rows], marker=".", label=key.replace("_ms", ""))
    axes[1, 0].set_ylabel("ms")
    axes[1, 0].legend()
    drops = np.diff([0] + [row["dropped"] for row in rows])
    axes[1, 1].bar(minutes, drops, width=0.3)
    axes[1, 1].set_ylabel("frames dropped per interval")
    for axis in axes[1]:
        axis.set_xlabel("minute")
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def counted(number, one, many):
    return f"{number} {one if number == 1 else many}"


def markdown(report, command):
    """docs/reports/soak.md from a run's soak.json: every figure from the run."""
    targets, rows, summary = report["targets"], report["rows"], report["summary"]
    after_first = [row for row in rows if row["minute"] >= 1.0] or rows[-1:]

    def target(name, value, wanted):
        return value, f"{wanted} ({'met' if targets[name]['met'] else 'MISSED'})"

    fds, threads = sorted({row["fds"] for row in after_first}), sorted({row["threads"] for row in after_first})
    growth = targets["resident memory growth after the first minute"]["value"]
    slope = targets["resident memory slope after the first minute, MB per hour (reported)"]["value"]
    latency = report["latency_ms"]
    table = [
        ("duration", f"{report['minutes']:g} min: {report['frames_delivered']} frames delivered "
                     f"({counted(report['video_loops'], 'loop', 'loops')} of the video)", ""),
        ("resident memory", *target("resident memory growth after the first minute",
                                    f"{after_first[0]['rss_mb']} MB at minute {after_first[0]['minute']:g}, "
                                    f"{rows[-1]['rss_mb']} MB at minute {rows[-1]['minute']:g}: growth {growth:.2%}, "
                                    f"slope {slope} MB/hour", f"at most {MEMORY_GROWTH_LIMIT:.0%}")),
        ("open file descriptors", *target("distinct fd counts after the first minute",
                                          f"{', '.join(map(str, fds))} at the samples after minute 1", "constant")),
        ("threads", *target("distinct thread counts after the first minute",
                            f"{', '.join(map(str, threads))} at the samples after minute 1", "constant")),
        ("latency, frame delivered to mask ready, every frame",
         *target("p99 / p50 latency", f"p50 {latency['p50']} ms, p99 {latency['p99']} ms: p99/p50 "
                                      f"{targets['p99 / p50 latency']['value']}", f"at most {TAIL_RATIO_LIMIT}")),
        ("frames", *target("frames delivered but not accounted for",
                           f"{report['frames_delivered']} delivered = {summary['frames_processed']} processed + "
                           f"{summary['frames_dropped']} dropped by the realtime policy + "
                           f"{summary['bad_frames_skipped']} bad; {report['freespace_lines']} free-space lines "
                           "written", "none lost")),
    ]
    worst = max(after_first, key=lambda row: row["latency_p99_ms"] or 0)
    inference = summary["stages"]["inference"]["mean_ms"]
    prose = [
        "What it shows: the stream as a robot runs it, beside a busy core. `bench/soak.py` runs `run_stream` with "
        "`--realtime` (the newest frame kept, later ones dropped and counted) and the free-space lines written, on a "
        f"camera made of `{report['video']}` (decoded again on every loop, delivered at {report['fps']:g} fps), with "
        f"{counted(report['busy_cores'], 'busy process', 'busy processes')} spinning beside it, pinned apart as a "
        f"robot pins SLAM. The model, `{report['model']}` on {counted(report['threads'], 'thread', 'threads')}, took "
        f"{inference:.1f} ms a frame on its core.",
        f"`{command}` on {report['machine']}, {report['date']}, printed:"]
    closing = (f"The worst sample's p99 was {worst['latency_p99_ms']} ms (at minute {worst['minute']:g}). The "
               "per-minute figures (resident memory, descriptors, threads, latency p50/p99, drops) are in the run's "
               "`soak.csv` and `soak.png`, and in docs/reports/data/soak.json. The stream keeps its statistics in "
               "bounded memory (running sums and the last 10,000 samples), so its summary does not grow with the "
               "run's length.")
    lines = ["# The soak: hours of streaming, measured", "", textwrap.fill(prose[0], 110), "", prose[1], "",
             "| measured | value | target |", "|---|---|---|",
             *(f"| {name} | {value} | {wanted} |" for name, value, wanted in table), "", textwrap.fill(closing, 110), ""]
    return "\n".join(lines)


def main(argv=None):
    from navseg_keras.lite.cli import (
        UserError,
        add_report_flags,
        add_threads_flag,
        check_threads,
        report_data_to_render,
    )
    from navseg_keras.lite.core.machine import cpu_name, machine_line
    from navseg_keras.lite.core.outputs import check_output_dir, publish_report
    from navseg_keras.lite.runtime import SegmentationRuntime
    from navseg_keras.lite.video.runner import StreamStats, run_stream

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=str(DEFAULT_MODEL), help=".tflite file")
    parser.add_argument("--video", default=str(DEFAULT_VIDEO), help="a real video, looped as the camera")
    parser.add_argument("--minutes", type=float, default=30.0, help="how long the stream runs")
    parser.add_argument("--fps", type=float, default=10.0,
                        help="the camera's frame rate (10: what navseg_general int8 sustains on one 2 GHz Xeon core)")
    add_threads_flag(parser, default=1)
    parser.add_argument("--busy-cores", type=int, default=1, help="processes spinning beside the stream")
    parser.add_argument("--interval", type=float, default=60.0, help="seconds between samples")
    parser.add_argument("--no-pin", action="store_true",
                        help="leave the stream and the busy cores to the scheduler (default: the busy "
                             "processes on the last cores, the stream on the others, as a robot pins SLAM)")
    parser.add_argument("--out", default="runs/soak", help="folder for the stream's outputs and the soak's report")
    add_report_flags(parser, "docs/reports/soak.md")
    args = parser.parse_args(argv)
    kept = report_data_to_render(args, parser)
    if kept is not None:
        Path(args.report).write_text(markdown(kept["report"], kept["command"]))
        return 0
    try:
        for value, option in ((args.minutes, "--minutes"), (args.fps, "--fps"), (args.interval, "--interval")):
            if not value > 0:
                raise UserError(f"{option} {value}: give a number above 0")
        args.threads = check_threads(args.threads)
        if args.busy_cores < 0:
            raise UserError(f"--busy-cores {args.busy_cores}: give 0 or more")
        if args.minutes * 60 < args.interval:
            raise UserError(f"--minutes {args.minutes:g} is shorter than one --interval of {args.interval:g} s: "
                            "no sample would be taken")
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        check_output_dir(out, "--out")
        runtime = SegmentationRuntime(args.model, num_threads=args.threads)
    except UserError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2

    print(f"soak: {Path(args.model).name}, {args.threads} thread(s), {args.busy_cores} busy core(s), camera "
          f"{Path(args.video).name} looped at {args.fps:g} fps for {args.minutes:g} min, on {cpu_name()} "
          f"({os.cpu_count()} cores)", flush=True)
    machine = machine_line()  # before the stream is pinned to its share of the cores
    stop = multiprocessing.Event()
    cores = sorted(os.sched_getaffinity(0))
    pin = not args.no_pin and args.busy_cores and len(cores) > args.busy_cores
    busy = cores[len(cores) - args.busy_cores:] if pin else [None] * args.busy_cores
    spinners = [multiprocessing.Process(target=spin, args=(stop, core), daemon=True) for core in busy]
    if pin:
        os.sched_setaffinity(0, set(cores[:len(cores) - args.busy_cores]))
        print(f"pinned: the stream on core(s) {cores[:len(cores) - args.busy_cores]}, busy on {busy}")
    for process in spinners:
        process.start()
    # the camera runs a moment past the last sample, so that every sample sees the stream running
    camera = LoopedCamera(args.video, args.fps, args.minutes * 60 + min(5.0, args.interval / 4))
    stats = StreamStats()
    monitor = Monitor(stats, camera, args.interval)
    freespace = out / "freespace.jsonl"
    try:
        monitor.start()
        summary = run_stream(runtime, camera, freespace=freespace, realtime=True, queue_size=1, stats=stats)
    finally:
        monitor.done.set()
        monitor.join()
        stop.set()
        for process in spinners:
            process.join(timeout=5)
    rows = monitor.rows
    with open(out / "soak.csv", "w") as csv:
        csv.write(",".join(COLUMNS) + "\n")
        for row in rows:
            csv.write(",".join("" if row[key] is None else str(row[key]) for key in COLUMNS) + "\n")
    plot(rows, out / "soak.png")
    latencies = np.concatenate(monitor.latencies)
    results = verdicts(rows, latencies, summary, camera)
    freespace_lines = sum(1 for _ in open(freespace))
    report = {"model": Path(args.model).name, "video": Path(args.video).name, "threads": args.threads,
              "busy_cores": args.busy_cores, "fps": args.fps, "minutes": args.minutes, "cpu": cpu_name(),
              "machine": machine, "date": time.strftime("%Y-%m-%d"), "video_loops": camera.loops,
              "frames_delivered": camera.delivered, "freespace_lines": freespace_lines, "summary": summary,
              "rows": rows, "targets": {name: {"value": value, "limit": limit, "met": met}
                                        for name, (value, limit, met) in results.items()}}
    latency = {"p50": round(float(np.percentile(latencies, 50)), 2), "p99": round(float(np.percentile(latencies, 99)), 2)}
    report["latency_ms"] = latency
    (out / "soak.json").write_text(json.dumps(report, indent=2))
    print(f"delivered {camera.delivered} frames ({camera.loops} loops of the video), processed "
          f"{summary['frames_processed']}, dropped by the realtime policy {summary['frames_dropped']}, bad "
          f"{summary['bad_frames_skipped']}; free-space lines {freespace_lines}; latency (every frame) p50 "
          f"{latency['p50']} ms, p99 {latency['p99']} ms; inference mean {summary['stages']['inference']['mean_ms']} ms")
    for name, (value, limit, met) in results.items():
        target = "" if limit is None else f" (target {'<=' if 'growth' in name or 'p99' in name else '=='} {limit})"
        print(f"  {'met ' if met else 'MISSED'} {name}: {value}{target}")
    print(f"wrote {out / 'soak.csv'}, {out / 'soak.png'}, {out / 'soak.json'}")
    if args.report:
        command = " ".join(["python bench/soak.py", *(argv if argv is not None else sys.argv[1:])])
        publish_report(args.report, markdown(report, command), {"report": report, "command": command})
        print(f"wrote {args.report} and its data")
    return 0 if all(met for _, _, met in results.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
