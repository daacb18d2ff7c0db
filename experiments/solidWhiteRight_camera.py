"""Estimates the camera of the shared driving video from its lane lines and writes its camera file.

    python experiments/solidWhiteRight_camera.py [--video ../shared/videos/solidWhiteRight.mp4] [--frame 100]
        [--out docs/examples/solidWhiteRight_camera.yaml]

No calibration of the video's dashcam exists. The intrinsics are assumed: a 58 degree horizontal
field of view (a common dashcam's), the principal point at the image's centre, no lens distortion
(the lane lines are straight in the frames); the mount is measured from
one frame: the white pixels along the ego lane's two lines are fitted with straight lines, which
meet at the horizon (giving the pitch), and the lane's width in pixels near the bottom, against a
3.66 m US interstate lane, gives the lens's height (on flat ground, width_px / (row - horizon)
= lane_m / height_m, whatever the focal length).
"""

import argparse
import math
from pathlib import Path

import cv2
import numpy as np

from navseg_keras.lite.core.outputs import PUBLISH_HELP, docs_target

REPO = Path(__file__).resolve().parents[1]
FIELD_OF_VIEW_DEG = 58.0  # assumed, horizontal
LANE_M = 3.66
WIDTH_ROW = 535


def lane_lines(frame):
    """``(right, left)``, each ``(a, b)`` with x = a * row + b, fitted to the ego lane's white pixels."""
    white = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) > 200
    centre = frame.shape[1] // 2
    right, left = [], []
    for row in range(330, frame.shape[0], 5):
        xs = np.flatnonzero(white[row])
        if (xs > centre).any():
            right.append((xs[xs > centre].min(), row))
        if (xs < centre).any():
            left.append((xs[xs < centre].max(), row))
    fits = []
    for points in (right, left):
        if len(points) < 4:
            raise SystemExit("error: too few lane-line pixels in this frame; choose another --frame")
        points = np.array(points, np.float64)
        fits.append(np.polyfit(points[:, 1], points[:, 0], 1))
    return fits


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--video", default=str(REPO.parent / "shared" / "videos" / "solidWhiteRight.mp4"))
    parser.add_argument("--frame", type=int, default=100)
    parser.add_argument("--out", help="default: docs/examples/solidWhiteRight_camera.yaml under runs/, or docs/ with "
                                      "--publish")
    parser.add_argument("--publish", action="store_true", help=PUBLISH_HELP)
    args = parser.parse_args()
    args.out = args.out or docs_target(REPO, "docs/examples/solidWhiteRight_camera.yaml", args.publish)
    capture = cv2.VideoCapture(args.video)
    capture.set(cv2.CAP_PROP_POS_FRAMES, args.frame)
    ok, frame = capture.read()
    if not ok:
        raise SystemExit(f"error: --video {args.video}: cannot read frame {args.frame}")
    height, width = frame.shape[:2]
    focal_px = round((width / 2) / math.tan(math.radians(FIELD_OF_VIEW_DEG / 2)), 1)
    cx, cy = (width - 1) / 2, (height - 1) / 2
    (a_right, b_right), (a_left, b_left) = lane_lines(frame)
    horizon = (b_left - b_right) / (a_right - a_left)
    pitch = math.degrees(math.atan((cy - horizon) / focal_px))  # positive looking down: horizon above cy
    width_px = (a_right - a_left) * WIDTH_ROW + b_right - b_left
    height_m = LANE_M * (WIDTH_ROW - horizon) / width_px
    print(f"lane lines of frame {args.frame}: x = {a_right:.3f} row + {b_right:.1f} and x = {a_left:.3f} row + "
          f"{b_left:.1f}; they meet at row {horizon:.1f} (the horizon)")
    print(f"pitch {pitch:.2f} deg (positive looking down); at row {WIDTH_ROW} the lane is {width_px:.0f} px wide: "
          f"height {height_m:.2f} m for a {LANE_M} m lane")
    text = f"""# The camera of ../shared/videos/solidWhiteRight.mp4 (960x540 dashcam), written by
# python experiments/solidWhiteRight_camera.py --publish: no calibration of it exists, so ranges read with it
# are approximate.
# - Intrinsics: assumed, a {FIELD_OF_VIEW_DEG:g} degree horizontal field of view, the principal point at the
#   image's centre, no lens distortion (the lane lines are straight in the frames).
# - Pitch: the ego lane's lines in frame {args.frame} meet at row {horizon:.1f}, the horizon, {horizon - cy:.1f} rows
#   below the image's centre.
# - Height: at row {WIDTH_ROW} the lane is {width_px:.0f} pixels wide, {WIDTH_ROW - horizon:.1f} rows below the horizon;
#   a {LANE_M} m US interstate lane puts the lens {height_m:.2f} m above the road.
# Replace it with your own camera_calibration output and a measured mount.
image_width: {width}
image_height: {height}
camera_name: solidWhiteRight_estimate
camera_matrix: {{rows: 3, cols: 3, data: [{focal_px}, 0.0, {cx}, 0.0, {focal_px}, {cy}, 0.0, 0.0, 1.0]}}
distortion_model: plumb_bob
distortion_coefficients: {{rows: 1, cols: 5, data: [0.0, 0.0, 0.0, 0.0, 0.0]}}
mount: {{height_m: {height_m:.2f}, pitch_deg: {pitch:.2f}, roll_deg: 0.0, frame_id: camera_ground}}
# a car on a highway: a longer scan and a coarser, larger grid than the defaults for a ground robot
scan: {{range_min_m: 2.0, range_max_m: 60.0}}
grid: {{resolution_m: 0.25, forward_m: 60.0, width_m: 30.0}}
"""
    Path(args.out).write_text(text)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
