"""The scan of the shared driving video, pictured: docs/img/scan_solidWhiteRight.png.

    python experiments/scan_picture.py [--model saved_models/navseg_general_int8.tflite] [--frame 100]
        [--camera docs/examples/solidWhiteRight_camera.yaml] [--out docs/img/scan_solidWhiteRight.png]

Streams the whole video through ``navseg stream``'s engine with the camera file (written by
experiments/solidWhiteRight_camera.py), checks that every frame got its scan line, and draws frame
``--frame``: the overlay (mask, boundary, the bird's-eye inset) beside the bird's-eye view in metres
(the grid: free green, unknown grey, occupied red; the LaserScan's returns as dots). Prints the
nearest return in three sectors of that frame's scan.
"""

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

from navseg_keras.lite.core.outputs import PUBLISH_HELP, docs_target

REPO = Path(__file__).resolve().parents[1]
SECTORS_DEG = {"left lane (8 to 20 deg)": (8, 20), "ahead (-3 to 3 deg)": (-3, 3),
               "right verge (-45 to -20 deg)": (-45, -20)}


def main():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from navseg_keras.lite.masks.overlay import draw_overlay
    from navseg_keras.lite.scan import GroundScanner, load_camera
    from navseg_keras.lite.scan.grid import FREE, OCCUPIED, with_inset
    from navseg_keras.lite.video.runner import run_stream
    from navseg_keras.model_files import load_predictor

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=str(REPO / "saved_models" / "navseg_general_int8.tflite"))
    parser.add_argument("--video", default=str(REPO.parent / "shared" / "videos" / "solidWhiteRight.mp4"))
    parser.add_argument("--camera", default=str(REPO / "docs" / "examples" / "solidWhiteRight_camera.yaml"))
    parser.add_argument("--frame", type=int, default=100)
    parser.add_argument("--out", help="default: docs/img/scan_solidWhiteRight.png under runs/, or docs/ with --publish")
    parser.add_argument("--publish", action="store_true", help=PUBLISH_HELP)
    args = parser.parse_args()
    args.out = args.out or docs_target(REPO, "docs/img/scan_solidWhiteRight.png", args.publish)
    kept = {}

    def keep(index, frame_bgr, prediction, boundary, ground=None):
        if index == args.frame:
            kept.update(frame=frame_bgr.copy(), mask=prediction.mask, boundary=boundary, ground=ground)

    with tempfile.TemporaryDirectory() as work:
        lines_path = Path(work) / "scan.jsonl"
        summary = run_stream(load_predictor(args.model, 2, backend="litert", announce=False), args.video,
                             scanner=GroundScanner(load_camera(args.camera)), scan=lines_path, on_frame=keep)
        lines = [json.loads(line) for line in lines_path.read_text().splitlines()]
    returns = [sum(r is not None for r in line["ranges"]) for line in lines]
    print(f"{summary['frames_processed']} frames segmented, {len(lines)} scan lines; returns per scan: median "
          f"{int(np.median(returns))} of {len(lines[0]['ranges'])} beams")
    if len(lines) != summary["frames_processed"] or not kept:
        raise SystemExit(f"error: expected a scan line for each of {summary['frames_processed']} frames and frame "
                         f"{args.frame} among them")
    ground = kept["ground"]
    scan = ground.scan
    angles = np.degrees(scan.angle_min + np.arange(len(scan.ranges)) * scan.angle_increment)
    for name, (low, high) in SECTORS_DEG.items():
        sector = scan.ranges[(angles >= low) & (angles <= high)]
        sector = sector[np.isfinite(sector)]
        print(f"frame {args.frame}, {name}: nearest return "
              + (f"{sector.min():.1f} m ({sector.size} beams)" if sector.size else "none"))

    drawn = with_inset(draw_overlay(kept["frame"], kept["mask"], kept["boundary"]), ground.occupancy)
    figure, (left, right) = plt.subplots(1, 2, figsize=(13, 4.6), gridspec_kw={"width_ratios": [1.78, 1]})
    left.imshow(drawn[..., ::-1])
    left.set_title(f"frame {args.frame}: ground, free-space boundary, bird's-eye inset")
    left.axis("off")
    cells = ground.grid
    picture = np.full(ground.occupancy.shape + (3,), 0.35)
    picture[ground.occupancy == FREE] = (0.35, 0.8, 0.25)
    picture[ground.occupancy == OCCUPIED] = (0.9, 0.15, 0.15)
    # x forward is up, y left is left: the image's columns run from +y to -y
    right.imshow(np.transpose(picture, (1, 0, 2))[::-1, ::-1], origin="upper",
                 extent=(cells.origin_y + cells.ny * cells.resolution, cells.origin_y,
                         cells.origin_x, cells.origin_x + cells.nx * cells.resolution))
    hit = np.isfinite(scan.ranges)
    bearing = scan.angle_min + np.flatnonzero(hit) * scan.angle_increment
    right.scatter(scan.ranges[hit] * np.sin(bearing), scan.ranges[hit] * np.cos(bearing), s=2, c="k",
                  label="LaserScan returns")
    right.set_xlim(cells.origin_y + cells.ny * cells.resolution, cells.origin_y)
    right.set_xlabel("y, metres to the left")
    right.set_ylabel("x, metres ahead")
    right.set_title("OccupancyGrid and LaserScan (ground frame)")
    right.legend(loc="lower left", fontsize=8)
    figure.tight_layout()
    figure.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
