"""Real-time ground segmentation on a video stream, with overlay and free-space output.

``python -m navseg_keras.stream --model M.tflite --source SOURCE [--output out.mkv]
[--masks DIR] [--freespace out.jsonl] [--show] [--realtime] [--smooth ALPHA] [--threads N]
[--reconnect [--reconnect-timeout SECONDS]] [--foxglove HOST:PORT] [--foxglove-mcap FILE]
[--camera cam.yaml [--scan scan.jsonl]]``

``--config RECIPE`` (instead of ``--model``) streams the file ``navseg export --config RECIPE`` wrote from the
recipe's run: what a recipe trained is what a robot runs, by one name.

``... --ros2 zenoh --input-topic /camera/image_raw [--zenoh-router tcp/127.0.0.1:7447]`` runs on a
live ROS 2 topic instead, beside nodes on rmw_zenoh (navseg_keras.lite.ros.ros2_zenoh, docs/guides/ros2.md).

SOURCE is a video file, a stream URL (rtsp://, http:// MJPEG), a camera index (``0``), an image
folder or a glob (``'frames/*.png'``). The overlay video is Matroska (or AVI), which stays
playable when the stream is killed. Bad frames are counted, named and skipped; Ctrl-C ends
cleanly and prints the summary. A source that stops delivering is named in one line; the stream
ends with its outputs closed (exit 2), or with ``--reconnect`` waits for it and resumes. A ``.tflite``
model runs on LiteRT without TensorFlow; a ``.keras`` model is accepted too. ``--foxglove``
serves a live Foxglove view (navseg_keras.lite.ros.foxglove_view), ``--foxglove-mcap`` records it. The engine is
:func:`navseg_keras.lite.video.runner.run_stream`.
"""

import json
import os
import sys
from pathlib import Path

from navseg_keras.lite.cli import (
    ArgumentParser,
    UserError,
    add_backend_flag,
    add_camera_flag,
    add_foxglove_flags,
    add_no_amx_flag,
    add_recipe_flags,
    add_threads_flag,
    apply_no_amx_flag,
    check_threads,
    load_recipe,
    open_foxglove_view,
    open_scanner,
)
from navseg_keras.lite.core.outputs import check_output_file, write_text_atomic
from navseg_keras.lite.ros.ros2_zenoh import DEFAULT_ROUTER
from navseg_keras.lite.video.runner import Reconnect, StreamError, format_summary, run_stream
from navseg_keras.lite.video.sinks import VIDEO_CODECS, video_size
from navseg_keras.model_files import load_predictor


def recipe_model(recipe, config):
    """The model a recipe made: the file ``navseg export --config`` wrote from its run (int8 if it made one)."""
    if recipe is None:
        raise UserError("--model is required (or give --config RECIPE: its exported model is streamed)")
    quants = [q.strip() for q in recipe.export.quant.split(",") if q.strip()]
    quant = "int8" if "int8" in quants else quants[0]
    model = Path(recipe.train.run_dir) / "tflite" / f"best_{quant}.tflite"
    if not model.is_file():
        raise UserError(f"--config {config}: {model} does not exist; export the recipe's run first "
                        f"(navseg export --config {config}) or give --model")
    return str(model)


def main(argv=None) -> int:
    parser = ArgumentParser(prog="navseg stream", description=__doc__.splitlines()[0])
    parser.add_argument("--model", help=".tflite (LiteRT, no TensorFlow) or .keras (default with --config: the "
                                        "file navseg export --config wrote for the recipe, its int8 one if it made one)")
    add_recipe_flags(parser, "exported model (train.run_dir/tflite)")
    parser.add_argument("--source", help="video file, stream URL, camera index, image folder or glob")
    parser.add_argument("--ros2", choices=("zenoh",),
                        help="instead of --source: subscribe to a live ROS 2 image topic and publish /navseg/mask, "
                             "/navseg/overlay and /navseg/freespace, as rmw_zenoh does (ROS 2 Jazzy and later; "
                             "pip install 'navseg-keras[zenoh]')")
    parser.add_argument("--input-topic", default="/camera/image_raw", help="with --ros2: the image topic")
    parser.add_argument("--input-type", default="Image", choices=("Image", "CompressedImage"),
                        help="with --ros2: its sensor_msgs type (both are received; this one is declared)")
    parser.add_argument("--zenoh-router", default=DEFAULT_ROUTER, help=f"with --ros2: the router (default {DEFAULT_ROUTER})")
    parser.add_argument("--ros-domain-id", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", 0)),
                        help="with --ros2: the ROS domain (default: $ROS_DOMAIN_ID, else 0)")
    parser.add_argument("--wait-for-router", type=float, nargs="?", const=float("inf"), metavar="SECONDS",
                        help="with --ros2: retry with growing pauses until the router answers (for SECONDS)")
    parser.add_argument("--output", help="overlay video (.mkv or .avi: playable even if the stream is killed)")
    parser.add_argument("--video-size", default="frame", metavar="SIZE",
                        help="the overlay video's size: frame (the input's), model (the model's input size, the "
                             "cheapest) or WIDTHxHEIGHT")
    parser.add_argument("--video-codec", default="mp4v", choices=sorted(VIDEO_CODECS),
                        help="the overlay video's encoder (mp4v: the cheapest that plays everywhere, "
                             "bench/stream_fps.py --codecs)")
    parser.add_argument("--masks", help="folder for one mask PNG per frame")
    parser.add_argument("--freespace", help="JSON-lines file: per frame, the free-space boundary per column")
    parser.add_argument("--temperature", type=float, default=1.0,
                        help="soften the probabilities by this before the per-frame confidence (fitted on labelled "
                             "val frames: docs/reports/confidence.md); 1 leaves them as the model gives them")
    parser.add_argument("--unsure-below", type=float, metavar="CONFIDENCE",
                        help="count the frames whose confidence (0 to 1: how sharp the free-space boundary is) is "
                             "below this")
    add_camera_flag(parser)
    parser.add_argument("--scan", metavar="FILE",
                        help="with --camera: JSON-lines file, per frame the LaserScan (stamp, angle_min, "
                             "angle_increment, ranges in metres, null for no return)")
    parser.add_argument("--show", action="store_true", help="show the overlay in a window")
    parser.add_argument("--realtime", action="store_true", help="drop frames rather than fall behind")
    parser.add_argument("--smooth", type=float, help="EMA factor ALPHA in [0, 1) for the ground probability")
    add_threads_flag(parser)
    add_backend_flag(parser)  # --backend auto: what is fastest on the board; the summary says which
    parser.add_argument("--reconnect", action="store_true",
                        help="when the camera, URL or file stops delivering, reopen it with growing waits "
                             "(0.5 s doubling to 8 s) and resume when it returns; the gap is counted")
    parser.add_argument("--reconnect-timeout", type=float, metavar="SECONDS",
                        help="with --reconnect: give up when the source has been gone this long (default: never)")
    add_foxglove_flags(parser)
    parser.add_argument("--max-frames", type=int, help="stop after this many frames")
    parser.add_argument("--summary-json", help="also write the summary here")
    parser.add_argument("--fp16", action="store_true",
                        help="fp16 arithmetic (XNNPACK; an fp16 export, on CPUs with fp16 arithmetic)")
    add_no_amx_flag(parser)
    args = parser.parse_args(argv)
    try:
        args.model = args.model or recipe_model(load_recipe(args), args.config)
        args.threads = check_threads(args.threads)
        if args.summary_json:
            check_output_file(args.summary_json, "--summary-json", (".json",))
        if args.reconnect_timeout is not None and not args.reconnect:
            raise UserError("--reconnect-timeout acts with --reconnect only: add --reconnect")
        if (args.source is None) == (args.ros2 is None):
            raise UserError("give one of --source (a video, URL, camera or folder) or --ros2 zenoh (a live topic)")
        reconnect = Reconnect(args.reconnect_timeout) if args.reconnect else None
        try:
            size = video_size(args.video_size)
        except ValueError as error:
            raise UserError(str(error)) from None
        if args.scan and not args.camera:
            raise UserError("--scan needs --camera FILE: the calibration and mount that put the boundary in metres")
        scanner = open_scanner(args)
        apply_no_amx_flag(args)
        predictor = load_predictor(args.model, args.threads, args.fp16, args.backend, announce=False)
        listeners, closers = [], []
        try:
            source = args.source
            if args.ros2:
                from navseg_keras.lite.ros.ros2_zenoh import ImageSubscription, Ros2Node, Ros2Outputs

                node = Ros2Node(args.zenoh_router, args.ros_domain_id, wait=args.wait_for_router)
                closers.append(node.close)
                source = ImageSubscription(node, args.input_topic, f"sensor_msgs/msg/{args.input_type}")
                closers.insert(0, source.close)
                ros_outputs = Ros2Outputs(node, source.header, ground=scanner is not None,
                                          unsure_below=args.unsure_below)
                closers.insert(0, ros_outputs.close)
                listeners.append(ros_outputs.offer)
            view = open_foxglove_view(args)
            if view is not None:
                closers.insert(0, view.close)
                listeners.append(lambda index, frame, prediction, boundary, ground=None:
                                 view.offer(frame, prediction, boundary, ground=ground))

            def on_frame(*heard, **ground):
                for listener in listeners:
                    listener(*heard, **ground)

            summary = run_stream(predictor, source, args.output, args.masks, args.freespace, args.smooth,
                                 args.realtime, args.show, args.max_frames, on_frame=on_frame if listeners else None,
                                 reconnect=reconnect,
                                 on_event=lambda message: print(f"source: {message}", file=sys.stderr, flush=True),
                                 scanner=scanner, scan=args.scan, temperature=args.temperature,
                                 unsure_below=args.unsure_below, video_size=size, video_codec=args.video_codec)
        finally:
            for close in closers:
                close()
        if view is not None:
            summary["foxglove"] = {"published": view.published, "dropped": view.dropped}
        if args.ros2:
            summary["ros2"] = {"received": source.received, "dropped_before_model": source.dropped,
                               "without_attachment": source.no_attachment, "other_types": source.wrong_type,
                               "published": ros_outputs.published, "dropped_publishing": ros_outputs.dropped}
    except (StreamError, UserError) as error:
        if getattr(error, "summary", None):
            print(format_summary(error.summary))
        print(f"error: {error}", file=sys.stderr)
        return 2
    summary["runtime"] = predictor.kind
    print(format_summary(summary))
    if "ros2" in summary:
        print("ros2: " + ", ".join(f"{key.replace('_', ' ')} {value}" for key, value in summary["ros2"].items()))
    if "foxglove" in summary:
        print(f"foxglove: {summary['foxglove']['published']} frames published, {summary['foxglove']['dropped']} dropped "
              "(the view keeps the newest)")
    print(f"model {args.model} ({predictor.kind})")
    if args.summary_json:
        try:
            write_text_atomic(args.summary_json, json.dumps(summary, indent=2))
        except UserError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
    return 130 if summary["interrupted"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
