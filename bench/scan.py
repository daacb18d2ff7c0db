"""The camera as a laser scanner: what the projection costs beside the model, and how far it is off.

    python bench/scan.py [--models saved_models/navseg_general_int8.tflite ...] [--threads 2] [--frames 200]
    python bench/scan.py --report docs/reports/scan.md      # the report, its data kept beside it
    python bench/scan.py --render-from docs/reports/data/scan.json --report docs/reports/scan.md

On a rendered scene (navseg_keras.lite.scan.scene: a flat checkered ground and four boxes at
known positions, a 960x540 camera with barrel distortion, 0.8 m up, pitched 8 degrees down,
rolled 1.5 degrees), in one process:

- cost: per frame, the free-space boundary to the LaserScan (projection and resampling), the
  OccupancyGrid, and both messages built and serialized to CDR, against each model's own time on
  the same frame (LiteRT, ``--threads``), printed as milliseconds and as a share of the model's time;
- geometry: the range and bearing errors of the columns that see a box's foot and of the beams
  that see a box, by distance, with the mount as calibrated and with its pitch mis-measured by
  5 degrees: believed 13 degrees down where it is 8 (the error docs/guides/ros2.md quotes).
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from navseg_keras.lite.cli import add_report_flags, add_threads_flag, report_data_to_render
from navseg_keras.lite.core.outputs import publish_report

REPO = Path(__file__).resolve().parents[1]
MODELS = [REPO / "saved_models" / "navseg_general_int8.tflite",
          REPO / "saved_models" / "lraspp_minimalistic_general_int8.tflite"]
CALIBRATION = {"image_width": 960, "image_height": 540,
               "camera_matrix": {"rows": 3, "cols": 3, "data": [600.0, 0.0, 478.3, 0.0, 602.0, 265.1, 0.0, 0.0, 1.0]},
               "distortion_model": "plumb_bob",
               "distortion_coefficients": {"rows": 1, "cols": 5, "data": [-0.28, 0.09, 0.0006, -0.0004, 0.0]},
               "mount": {"height_m": 0.8, "pitch_deg": 8.0, "roll_deg": 1.5}}
BANDS = ((0.0, 3.0), (3.0, 6.0), (6.0, 8.0))


def scene_boxes():
    from navseg_keras.lite.scan.scene import Box

    return [Box(2.0, 2.6, -1.8, -0.6, 0.5), Box(4.0, 4.5, 0.3, 1.6, 1.0), Box(7.5, 8.0, -3.0, 0.0, 1.0),
            Box(6.0, 6.4, 2.0, 3.5, 0.8)]


def median_ms(work, frames):
    times = []
    for _ in range(frames):
        start = time.perf_counter()
        work()
        times.append((time.perf_counter() - start) * 1000)
    return float(np.median(times))


def cost(camera, frame, mask, models, threads, frames):
    from navseg_keras.lite.masks.freespace import freespace_boundary
    from navseg_keras.lite.ros.rosbag import output_typestore
    from navseg_keras.lite.scan import GroundScanner
    from navseg_keras.lite.scan.messages import ground_messages
    from navseg_keras.model_files import load_predictor

    scanner = GroundScanner(camera)
    boundary = freespace_boundary(mask)
    scanner.update(mask.shape, boundary)  # the tables, once per image size
    store = output_typestore()
    header = store.types["std_msgs/msg/Header"](stamp=store.types["builtin_interfaces/msg/Time"](sec=1, nanosec=0),
                                                frame_id="camera")

    def scan_and_messages():
        view = scanner.update(mask.shape, boundary)
        for _, message in ground_messages(view, header, store):
            store.serialize_cdr(message, message.__msgtype__)

    projection = median_ms(lambda: scanner.projector.project(boundary), frames)
    grid = median_ms(lambda: scanner.grid.occupancy(boundary, scanner.projector.project(boundary)), frames) - projection
    result = {"columns": camera.width, "frames": frames, "grid_cells": f"{scanner.grid.nx}x{scanner.grid.ny}",
              "projection_ms": projection, "grid_ms": grid, "total_ms": median_ms(scan_and_messages, frames),
              "threads": threads, "models": []}
    rgb = np.ascontiguousarray(frame[..., ::-1])
    for path in models:
        predictor = load_predictor(str(path), threads, backend="litert", announce=False)
        batch = predictor.preprocess(rgb)
        model = median_ms(lambda: predictor.logits(batch), max(20, frames // 4))  # noqa: B023 - called at once
        result["models"].append({"model": path.name, "model_ms": model})
    return result


def geometry(camera, mask):
    from navseg_keras.lite.masks.freespace import freespace_boundary
    from navseg_keras.lite.scan.camera_files import camera_from_mapping
    from navseg_keras.lite.scan.projection import GroundProjector
    from navseg_keras.lite.scan.scene import beam_truth, steady_beams, true_contacts

    boxes = scene_boxes()
    boundary = freespace_boundary(mask)
    truth = true_contacts(camera, boxes, boundary)
    true_range = np.hypot(truth[:, 0], truth[:, 1])
    true_bearing = np.degrees(np.arctan2(truth[:, 1], truth[:, 0]))
    rows = []
    for label, pitch_error in (("as calibrated", 0.0), ("pitch_deg 5 too high", 5.0)):
        believed = camera_from_mapping({**CALIBRATION, "mount": {**CALIBRATION["mount"],
                                                                 "pitch_deg": CALIBRATION["mount"]["pitch_deg"]
                                                                 + pitch_error}})
        scan = GroundProjector(believed).project(boundary)
        estimated = np.hypot(scan.column_x, scan.column_y)
        bearing = np.degrees(np.arctan2(scan.column_y, scan.column_x))
        angles = scan.angle_min + np.arange(len(scan.ranges)) * scan.angle_increment
        beams = beam_truth(boxes, angles)
        steady = steady_beams(beams)
        for low, high in BANDS:
            columns = np.isfinite(true_range) & (true_range >= low) & (true_range < high)
            relative = np.abs(estimated - true_range)[columns] / true_range[columns]
            in_band = steady & (beams >= low) & (beams < high)
            beam_error = np.abs(scan.ranges[in_band] - beams[in_band]) / beams[in_band]
            rows.append({"mount": label, "low_m": low, "high_m": high, "columns": int(columns.sum()),
                         "range_error_median": float(np.median(relative)), "range_error_max": float(np.max(relative)),
                         "bearing_error_max_deg": float(np.max(np.abs(bearing - true_bearing)[columns])),
                         "beams": int(in_band.sum()), "beam_error_max": float(np.nanmax(beam_error))})
    return rows


def table(report):
    """The figures as the script prints them: geometry by mount and band, then the cost a frame."""
    lines = [f"machine: {report['machine']}; rendered scene {report['scene']}", "",
             "geometry (columns that see a box's foot; beams that see a box, beyond 0.4 degree of its edges):",
             f"  {'mount':<22} {'band m':<8} {'columns':>7} {'range err med':>13} {'max':>7} {'bearing max':>11} "
             f"{'beams':>5} {'beam err max':>12}"]
    for row in report["geometry"]:
        lines.append(f"  {row['mount']:<22} {row['low_m']:g}-{row['high_m']:g}{'':<4} {row['columns']:>7} "
                     f"{row['range_error_median']:>12.2%} {row['range_error_max']:>7.2%} "
                     f"{row['bearing_error_max_deg']:>9.3f} deg {row['beams']:>5} {row['beam_error_max']:>11.2%}")
    cost = report["cost"]
    grid_label = f"OccupancyGrid ({cost['grid_cells']} cells)"
    lines += ["", f"cost per frame at {cost['columns']} columns (median of {cost['frames']}):",
              f"  LaserScan (projection, resampling)  {cost['projection_ms']:7.3f} ms",
              f"  {grid_label:<36}{cost['grid_ms']:7.3f} ms",
              f"  both, with their messages in CDR    {cost['total_ms']:7.3f} ms"]
    for row in cost["models"]:
        lines.append(f"  beside {row['model']}: the model {row['model_ms']:.2f} ms; scan, grid and messages "
                     f"{cost['total_ms'] / row['model_ms']:.3f} of it")
    return "\n".join(lines)


def markdown(report, command):
    """docs/reports/scan.md from the run's data: the table, and what it says with the figures it says it with."""
    rows = report["geometry"]
    calibrated = [r for r in rows if r["mount"] == "as calibrated"]
    tilted = [r for r in rows if r["mount"] != "as calibrated"]
    cost = report["cost"]
    fastest = min(cost["models"], key=lambda r: r["model_ms"]) if cost["models"] else None
    far = max(r["high_m"] for r in calibrated)
    return "\n".join([
        "# The camera as a laser scanner: accuracy and cost", "",
        f"{report['date']}, {report['machine']}, `{command}`. The scene is rendered with",
        "known geometry (`navseg_keras.lite.scan.scene`): a flat checkered ground and four boxes 2 to 8 m away,",
        "seen by a 960x540 camera with barrel distortion (k1 -0.28), 0.8 m up, pitched 8 degrees down and",
        "rolled 1.5 degrees. The ground mask is the rendered one, so the figures measure the projection, not a",
        "model. Columns are checked where they see a box's foot; beams where they see a box, leaving out those",
        "within 0.4 degree of a box's edge (there a beam keeps the nearer surface of the columns it spans).", "",
        "```", table(report), "```", "",
        "What it says:", "",
        f"- As calibrated, every column and beam that sees a box is within "
        f"{max(max(r['range_error_max'], r['beam_error_max']) for r in calibrated):.1%} of its range to {far:g} m,",
        f"  and its bearing within {max(r['bearing_error_max_deg'] for r in calibrated):.3f} degree: half a pixel "
        "row at the contact is the whole error, and",
        "  it grows with range (the ground is seen ever more edge-on).",
        "- A pitch mis-measured by 5 degrees (believed 13 down where it is 8) reads every obstacle nearer:",
        f"  {tilted[0]['range_error_median']:.0%} at {tilted[0]['low_m']:g}-{tilted[0]['high_m']:g} m, "
        f"{tilted[-1]['range_error_median']:.0%} at {tilted[-1]['low_m']:g}-{tilted[-1]['high_m']:g} m (medians). "
        "The mount's pitch is the setting to measure most carefully; a roll",
        "  error tilts the scan instead.",
        f"- The scan, the grid and both messages serialized cost {cost['total_ms']:.2f} ms a frame at "
        f"{cost['columns']} columns"
        + (f",\n  against {fastest['model_ms']:.1f} ms for the fastest model timed ({fastest['model']}, "
           f"{cost['threads']} threads)." if fastest else "."), ""])


def main():
    from navseg_keras.lite.core.machine import machine_line
    from navseg_keras.lite.scan.camera_files import camera_from_mapping
    from navseg_keras.lite.scan.scene import render

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=[str(m) for m in MODELS], help=".tflite files to time beside")
    add_threads_flag(parser)
    parser.add_argument("--frames", type=int, default=200, help="timed repetitions of each step")
    add_report_flags(parser, "docs/reports/scan.md")
    args = parser.parse_args()
    kept = report_data_to_render(args, parser)
    if kept is not None:
        Path(args.report).write_text(markdown(kept["report"], kept["command"]))
        return
    camera = camera_from_mapping(CALIBRATION, "bench/scan.py")
    frame, mask = render(camera, scene_boxes())
    report = {"machine": machine_line(), "date": time.strftime("%Y-%m-%d"),
              "scene": f"{camera.width}x{camera.height}, {len(scene_boxes())} boxes",
              "geometry": geometry(camera, mask),
              "cost": cost(camera, frame, mask, [Path(m) for m in args.models], args.threads, args.frames)}
    print(table(report))
    if args.report:
        command = " ".join(["python bench/scan.py", *sys.argv[1:]])
        publish_report(args.report, markdown(report, command), {"report": report, "command": command})


if __name__ == "__main__":
    main()
