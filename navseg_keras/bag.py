"""Ground segmentation of a ROS bag's image topic, written as a new ROS 2 bag.

``python -m navseg_keras.bag --model M.tflite --input BAG --topic TOPIC --out DIR [--copy-all]``

BAG is a ROS 1 ``.bag``, a ROS 2 bag folder (sqlite3 or MCAP storage) or a ``.mcap``/``.db3``
file; TOPIC a ``sensor_msgs/msg/Image`` (bgr8, rgb8, mono8, yuv422 and the like) or
``CompressedImage`` topic. DIR becomes a ROS 2 bag (MCAP) holding /navseg/mask (mono8, 0 not
ground / 1 ground, the input's size and header), /navseg/overlay (bgr8) and /navseg/freespace
(geometry_msgs/msg/PolygonStamped, x = column, y = boundary row), and with ``--camera cam.yaml``
/navseg/scan (LaserScan) and /navseg/grid (OccupancyGrid); ``--copy-all`` passes every
input topic through. The bag is readable at any point: Ctrl-C or SIGTERM end it cleanly, a kill
loses at most the last ``--segment-frames`` frames. ``--foxglove HOST:PORT`` serves a live
Foxglove view while it runs, ``--foxglove-mcap FILE`` records that view. Needs ``pip install 'navseg-keras[ros]'``.
The engine is :func:`navseg_keras.lite.ros.bagrun.run_bag`.
"""

import json
import signal
import sys

from navseg_keras.lite.cli import (
    ArgumentParser,
    add_backend_flag,
    add_camera_flag,
    add_foxglove_flags,
    add_threads_flag,
    check_threads,
    open_foxglove_view,
    open_scanner,
    run_main,
)
from navseg_keras.lite.core.outputs import check_output_file, write_text_atomic


def _progress():
    """``on_progress(done, total)``: a line rewritten in place on a terminal, every tenth otherwise."""
    tty = sys.stderr.isatty()
    last = [-1]

    def on_progress(done, total):
        if tty:
            print(f"\r{done}/{total} frames", end="" if done < total else "\n", file=sys.stderr, flush=True)
        elif total and (10 * done) // total != last[0]:
            last[0] = (10 * done) // total
            print(f"{done}/{total} frames", file=sys.stderr, flush=True)
    return on_progress


def _terminate(signum, frame):
    raise KeyboardInterrupt  # SIGTERM ends the run as Ctrl-C does: the bag closed, nothing lost


def _main(argv):
    parser = ArgumentParser(prog="navseg bag", description=__doc__.splitlines()[0])
    parser.add_argument("--model", required=True, help=".tflite (LiteRT, no TensorFlow) or .keras")
    parser.add_argument("--source", "--input", dest="input", required=True,
                        help="ROS 1 .bag, ROS 2 bag folder, .mcap or .db3 file (--source as in navseg stream; "
                             "--input, its earlier name, still works)")
    parser.add_argument("--topic", required=True, help="the image topic to segment (Image or CompressedImage)")
    # --out names folders on every command, and a ROS 2 bag is a folder (--output, its earlier name, still works)
    parser.add_argument("--out", "--output", dest="output", required=True,
                        help="folder for the new ROS 2 bag (MCAP); must not exist")
    parser.add_argument("--copy-all", action="store_true", help="pass every input topic through unchanged")
    parser.add_argument("--no-overlay", action="store_true",
                        help="leave out /navseg/overlay (a frame-sized bgr8 picture for people: a planner reads the "
                             "mask, the boundary and the scan; bench/bag_io.py measures what it costs)")
    parser.add_argument("--segment-frames", type=int, default=50,
                        help="frames per MCAP file of the output: what a kill may lose (default 50)")
    add_camera_flag(parser)
    add_foxglove_flags(parser)
    parser.add_argument("--max-frames", type=int, help="stop after this many frames")
    parser.add_argument("--summary-json", help="also write the summary here")
    add_threads_flag(parser)
    add_backend_flag(parser)
    args = parser.parse_args(argv)
    from navseg_keras.lite.ros.bagrun import format_summary, run_bag
    from navseg_keras.lite.ros.rosbag import open_bag
    from navseg_keras.model_files import load_predictor

    args.threads = check_threads(args.threads)
    if args.summary_json:
        check_output_file(args.summary_json, "--summary-json", (".json",))
    open_bag(args.input).close()  # a bad bag or camera file is named before the model loads
    scanner = open_scanner(args)
    predictor = load_predictor(args.model, args.threads, backend=args.backend, announce=False)
    view = open_foxglove_view(args)
    on_frame = None if view is None else view.offer
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        summary = run_bag(predictor, args.input, args.topic, args.output, args.copy_all, args.segment_frames,
                          args.max_frames, on_progress=_progress(), on_frame=on_frame, scanner=scanner,
                          overlay=not args.no_overlay)
    finally:
        signal.signal(signal.SIGTERM, previous)
        if view is not None:
            view.close()
    summary["runtime"] = predictor.kind
    print(format_summary(summary))
    if view is not None:
        print(f"foxglove: {view.published} frames published, {view.dropped} dropped (the view keeps the newest)")
    print(f"model {args.model} ({predictor.kind}); bag {args.output}")
    if args.summary_json:
        write_text_atomic(args.summary_json, json.dumps(summary, indent=2))
    return 130 if summary["interrupted"] else 0


def main(argv=None) -> int:
    return run_main(_main, sys.argv[1:] if argv is None else argv)


if __name__ == "__main__":
    raise SystemExit(main())
