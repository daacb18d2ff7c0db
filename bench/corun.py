"""Segmentation beside a SLAM front end on one machine: each alone, then both at once, with ratios.

    python bench/corun.py [--video ../shared/videos/solidWhiteRight.mp4] [--models A.tflite ...]
                          [--thread-counts 1,2] [--seconds 20] [--backend litert] [--out runs/corun]
                          [--publish docs/reports/onboard.md#corun]
    python bench/corun.py --render-from docs/reports/data/corun.json     # prints that table again

The paper's point is one board for segmentation and SLAM. The SLAM stand-in is a visual-odometry
front end built from OpenCV only, in its own process on one OpenCV thread: ORB features (1000
per frame) on the grey frame, brute-force Hamming matching with the ratio test against the
previous frame, the essential matrix with RANSAC and the relative pose (``cv2.recoverPose``).
The segmenter is a ``SegmentationRuntime`` on the same video's frames, in another process, with
``--threads`` threads, on the installed runtime that runs the file fastest alone (``--backend
auto``, the default; the kind column names it) or on the one ``--backend`` names. Both loop over the video for
``--seconds``.

For every model and thread count it measures the stand-in alone (once), the segmenter alone,
and both together; prints the stand-in's frames per second, the segmenter's latency p50/p90 and
frames per second, each process's peak memory, the slowdown of each beside the other, and
whether both keep up with a 30 fps camera. Default models: the shipped int8 files.
``--publish DOC#NAME`` writes the table and what it shows into DOC's generated block NAME and
keeps the run's data in docs/reports/data/NAME.json.
"""

import argparse
import json
import multiprocessing
import sys
import time
from pathlib import Path

import numpy as np

from navseg_keras.lite.cli import (
    add_publish_flag,
    add_thread_counts_flags,
    check_publish_target,
    printed_from_kept_data,
    publish_table,
    thread_counts,
)

REPO = Path(__file__).resolve().parents[1]
CAMERA_FPS = 30.0
FRAMES = 60  # frames each process cycles through


def peak_rss_mb():
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def frames(video, limit=FRAMES, code=None):
    """The first ``limit`` frames of the video, decoded once (RGB, or converted with ``code``).

    Decoded up front so that neither process times the decoder; a limit keeps both processes'
    memory to what a robot's frame buffer would hold.
    """
    import cv2

    code = cv2.COLOR_BGR2RGB if code is None else code
    capture = cv2.VideoCapture(str(video))
    out = []
    while len(out) < limit:
        ok, frame = capture.read()
        if not ok:
            break
        out.append(cv2.cvtColor(frame, code))
    capture.release()
    if not out:
        raise SystemExit(f"error: no frames could be read from {video}")
    return out


def slam_worker(video, seconds, start, results):
    """Visual-odometry front end on one core; reports frames per second and peak memory."""
    import cv2

    cv2.setNumThreads(1)
    grey = frames(video, code=cv2.COLOR_BGR2GRAY)
    height, width = grey[0].shape
    camera = np.array([[0.9 * width, 0, width / 2], [0, 0.9 * width, height / 2], [0, 0, 1]])
    orb = cv2.ORB_create(nfeatures=1000)
    matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
    previous = orb.detectAndCompute(grey[0], None)
    start.wait()
    count, poses, began = 0, 0, time.perf_counter()
    while time.perf_counter() - began < seconds:
        keypoints, descriptors = orb.detectAndCompute(grey[(count + 1) % len(grey)], None)
        if descriptors is not None and previous[1] is not None:
            pairs = [m for m, n in (p for p in matcher.knnMatch(previous[1], descriptors, k=2) if len(p) == 2)
                     if m.distance < 0.75 * n.distance]
            if len(pairs) >= 8:
                a = np.float32([previous[0][m.queryIdx].pt for m in pairs])
                b = np.float32([keypoints[m.trainIdx].pt for m in pairs])
                try:  # a degenerate set (the loop's wrap to the first frame) fails an assertion
                    essential, inliers = cv2.findEssentialMat(a, b, camera, cv2.RANSAC, 0.999, 1.0)
                    if essential is not None and essential.shape == (3, 3):
                        cv2.recoverPose(essential, a, b, camera, mask=inliers)
                        poses += 1
                except cv2.error:
                    pass
        previous = (keypoints, descriptors)
        count += 1
    elapsed = time.perf_counter() - began
    results.put(("slam", {"fps": count / elapsed, "poses": poses, "frames": count, "peak_rss_mb": peak_rss_mb()}))


def segmenter_worker(model, threads, backend, video, seconds, start, results):
    """The segmenter over the video's frames; reports latency percentiles and peak memory."""
    from navseg_keras.lite.runtime import SegmentationRuntime, fastest_runtime

    if backend == "auto":  # timed alone, before the barrier
        runtime = fastest_runtime(model, threads)[0]
    else:
        runtime = SegmentationRuntime(model, num_threads=threads, backend=backend)
    batches = [runtime.preprocess(f) for f in frames(video)]
    for batch in batches[:5]:
        runtime.logits(batch)
    start.wait()
    times, began = [], time.perf_counter()
    while time.perf_counter() - began < seconds:
        t = time.perf_counter()
        runtime.logits(batches[len(times) % len(batches)])
        times.append((time.perf_counter() - t) * 1000.0)
    t = np.asarray(times)
    results.put(("segmenter", {"p50_ms": float(np.percentile(t, 50)), "p90_ms": float(np.percentile(t, 90)),
                               "fps": len(t) / (time.perf_counter() - began), "peak_rss_mb": peak_rss_mb(),
                               "kind": runtime.kind}))


def run(workers, seconds):
    """Starts the workers together (a barrier after their set-up) and collects their reports."""
    context = multiprocessing.get_context("spawn")
    start, results = context.Barrier(len(workers)), context.Queue()
    processes = [context.Process(target=target, args=(*args, seconds, start, results)) for target, args in workers]
    for process in processes:
        process.start()
    reports = dict(results.get(timeout=seconds + 300) for _ in processes)
    for process in processes:
        process.join()
    return reports


def _span(values, digits=2):
    low, high = min(values), max(values)
    return f"{low:.{digits}f}" if f"{low:.{digits}f}" == f"{high:.{digits}f}" else f"{low:.{digits}f}-{high:.{digits}f}"


def render(data):
    """The co-run table of a run's data and what it shows, every figure from it, Markdown."""
    slam_alone, rows = data["slam_alone"], data["rows"]
    lines = [f"Printed by `{data['command']}` on {data['machine']}, {data['date']} ({data['seconds']:g} s per run). "
             f"The stand-in alone: {slam_alone['fps']:.1f} frames/s on one core, {slam_alone['peak_rss_mb']:.0f} MB "
             "peak. Beside it:", "",
             "| model | runtime | threads | segmenter p50 alone | beside SLAM | segmenter fps beside | SLAM fps beside "
             "| both >= 30 fps |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        seg, slam = r["beside_slam"], r["slam_beside"]
        both = seg["fps"] >= CAMERA_FPS and slam["fps"] >= CAMERA_FPS
        lines.append(f"| {r['model']} | {r['kind']} | {r['threads']} | {r['alone']['p50_ms']:.1f} ms | "
                     f"{seg['p50_ms']:.1f} ms | {seg['fps']:.1f} | {slam['fps']:.1f} | {'yes' if both else 'no'} |")
    lines.append("")
    for count in sorted({r["threads"] for r in rows}):
        at = [r for r in rows if r["threads"] == count]
        slower = [r["beside_slam"]["p50_ms"] / r["alone"]["p50_ms"] for r in at]
        slam = [r["slam_beside"]["fps"] / slam_alone["fps"] for r in at]
        keep = [r["model"] for r in at if r["beside_slam"]["fps"] >= CAMERA_FPS and r["slam_beside"]["fps"] >= CAMERA_FPS]
        lines.append(f"- {count} thread{'s' if count > 1 else ''}: the segmenter's p50 beside SLAM is x{_span(slower)} its "
                     f"p50 alone, SLAM keeps x{_span(slam)} of its rate alone; both keep a 30 fps camera's pace with "
                     + (", ".join(keep) if keep else "none of the models") + ".")
    return "\n".join(lines) + "\n"


def main():
    if printed_from_kept_data(render):  # the table from kept data: nothing is run
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--video", default=str(REPO.parent / "shared" / "videos" / "solidWhiteRight.mp4"),
                        help="the video the segmenter streams")
    parser.add_argument("--models", nargs="+", default=[str(REPO / "saved_models" / f"{name}_int8.tflite")
                                                        for name in ("enet", "navseg_pruned", "navseg_skip_pruned")],
                        help=".tflite files, each timed alone and beside the co-running work")
    add_thread_counts_flags(parser, default="1,2")
    parser.add_argument("--seconds", type=float, default=20.0, help="how long each co-run lasts")
    parser.add_argument("--backend", default="auto", help="litert, openvino, or auto (the faster one installed "
                        "for each file and thread count; the kind column says which ran)")
    parser.add_argument("--out", default="runs/corun", help="folder for the table (corun.json)")
    add_publish_flag(parser, "docs/reports/onboard.md#corun")
    args = parser.parse_args()
    check_publish_target(parser, args.publish)  # before the minutes of work, not after them
    if not Path(args.video).exists():
        raise SystemExit(f"error: video not found: {args.video} (give --video)")
    threads = list(thread_counts(args))
    slam_alone = run([(slam_worker, (args.video,))], args.seconds)["slam"]
    print(f"SLAM stand-in alone: {slam_alone['fps']:.1f} frames/s on one core, peak {slam_alone['peak_rss_mb']:.0f} MB")
    rows = []
    for model in args.models:
        for count in threads:
            segmenter = (segmenter_worker, (model, count, args.backend, args.video))
            alone = run([segmenter], args.seconds)["segmenter"]
            together = run([segmenter, (slam_worker, (args.video,))], args.seconds)
            rows.append({"model": Path(model).name, "kind": alone["kind"], "threads": count, "alone": alone,
                         "beside_slam": together["segmenter"], "slam_beside": together["slam"]})
    header = (f"{'model':<30} {'kind':<16} {'thr':>3} {'seg p50 alone':>13} {'beside':>7} {'x':>5} "
              f"{'seg fps beside':>14} {'SLAM fps beside':>15} {'x alone':>7} {'RSS seg/SLAM MB':>15} 30 fps both")
    print(header)
    print("-" * len(header))
    for r in rows:
        seg, slam = r["beside_slam"], r["slam_beside"]
        both = seg["fps"] >= CAMERA_FPS and slam["fps"] >= CAMERA_FPS
        print(f"{r['model']:<30} {r['kind']:<16} {r['threads']:>3} {r['alone']['p50_ms']:>10.1f} ms "
              f"{seg['p50_ms']:>5.1f}ms {seg['p50_ms'] / r['alone']['p50_ms']:>5.2f} {seg['fps']:>14.1f} "
              f"{slam['fps']:>15.1f} {slam['fps'] / slam_alone['fps']:>7.2f} "
              f"{seg['peak_rss_mb']:>7.0f}/{slam['peak_rss_mb']:<7.0f} {'yes' if both else 'no'}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "corun.json").write_text(json.dumps({"command": "python bench/corun.py", "seconds": args.seconds,
                                                "cores": multiprocessing.cpu_count(), "slam_alone": slam_alone,
                                                "rows": rows}, indent=1))
    print(f"wrote {out / 'corun.json'}")
    if args.publish:
        from navseg_keras.lite.core.machine import machine_line

        data = {"command": "python bench/corun.py " + " ".join(sys.argv[1:]), "machine": machine_line(),
                "date": time.strftime("%Y-%m-%d"), "seconds": args.seconds, "slam_alone": slam_alone, "rows": rows}
        publish_table(render, data, args.publish)


if __name__ == "__main__":
    main()
