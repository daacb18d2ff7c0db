"""The camera as a laser scanner: what the projection costs beside the model, and how far it is off.

    python bench/scan.py [--models saved_models/navseg_general_int8.tflite ...] [--threads 2] [--frames 200]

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
import time
from pathlib import Path

import numpy as np

from navseg_keras.lite.cli import add_threads_flag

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
    total = median_ms(scan_and_messages, frames)
    print(f"\ncost per frame at {camera.width} columns (median of {frames}):")
    print(f"  LaserScan (projection, resampling)  {projection:7.3f} ms")
    print(f"  {f'OccupancyGrid ({scanner.grid.nx}x{scanner.grid.ny} cells)':<36}{grid:7.3f} ms")
    print(f"  both, with their messages in CDR    {total:7.3f} ms")
    rgb = np.ascontiguousarray(frame[..., ::-1])
    for path in models:
        predictor = load_predictor(str(path), threads, backend="litert", announce=False)
        batch = predictor.preprocess(rgb)
        model = median_ms(lambda: predictor.logits(batch), max(20, frames // 4))  # noqa: B023 - called at once
        print(f"  beside {path.name}: the model {model:.2f} ms; scan, grid and messages {total / model:.3f} of it")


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
    print("\ngeometry (columns that see a box's foot; beams that see a box, beyond 0.4 degree of its edges):")
    print(f"  {'mount':<22} {'band m':<8} {'columns':>7} {'range err med':>13} {'max':>7} {'bearing max':>11} "
          f"{'beams':>5} {'beam err max':>12}")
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
            print(f"  {label:<22} {low:g}-{high:g}{'':<4} {columns.sum():>7} {np.median(relative):>12.2%} "
                  f"{np.max(relative):>7.2%} {np.max(np.abs(bearing - true_bearing)[columns]):>9.3f} deg "
                  f"{in_band.sum():>5} {np.nanmax(beam_error):>11.2%}")


def main():
    from navseg_keras.lite.core.machine import machine_line
    from navseg_keras.lite.scan.camera_files import camera_from_mapping
    from navseg_keras.lite.scan.scene import render

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=[str(m) for m in MODELS], help=".tflite files to time beside")
    add_threads_flag(parser)
    parser.add_argument("--frames", type=int, default=200, help="timed repetitions of each step")
    args = parser.parse_args()
    camera = camera_from_mapping(CALIBRATION, "bench/scan.py")
    frame, mask = render(camera, scene_boxes())
    print(f"machine: {machine_line()}; rendered scene {camera.width}x{camera.height}, {len(scene_boxes())} boxes")
    geometry(camera, mask)
    cost(camera, frame, mask, [Path(m) for m in args.models], args.threads, args.frames)


if __name__ == "__main__":
    main()
