"""Real-time ground segmentation on a video stream, with overlay and free-space output.

``python -m navseg_keras.stream --model M.tflite --source SOURCE [--output out.mkv]
[--masks DIR] [--freespace out.jsonl] [--show] [--realtime] [--smooth ALPHA] [--threads N]
[--reconnect [--reconnect-timeout SECONDS]] [--foxglove HOST:PORT] [--foxglove-mcap FILE]``

SOURCE is a video file, a stream URL (rtsp://, http:// MJPEG), a camera index (``0``), an image
folder or a glob (``'frames/*.png'``). The overlay video is Matroska (or AVI), which stays
playable when the stream is killed. Bad frames are counted, named and skipped; Ctrl-C ends
cleanly and prints the summary. A source that stops delivering is named in one line; the stream
ends with its outputs closed (exit 2), or with ``--reconnect`` waits for it and resumes. A ``.tflite``
model runs on LiteRT without TensorFlow; a ``.keras`` model is accepted too. ``--foxglove``
serves a live Foxglove view (navseg_keras.lite.foxglove_view), ``--foxglove-mcap`` records it. The engine is
:func:`navseg_keras.lite.stream.run_stream`.
"""

import json
import sys

from navseg_keras.lite.cli import (
    ArgumentParser,
    UserError,
    add_backend_flag,
    add_foxglove_flags,
    add_no_amx_flag,
    add_threads_flag,
    apply_no_amx_flag,
    check_threads,
    open_foxglove_view,
)
from navseg_keras.lite.outputs import check_output_file, write_text_atomic
from navseg_keras.lite.stream import Reconnect, StreamError, format_summary, run_stream
from navseg_keras.predictors import load_predictor


def main(argv=None) -> int:
    parser = ArgumentParser(prog="python -m navseg_keras.stream", description=__doc__.splitlines()[0])
    parser.add_argument("--model", required=True, help=".tflite (LiteRT, no TensorFlow) or .keras")
    parser.add_argument("--source", required=True, help="video file, stream URL, camera index, image folder or glob")
    parser.add_argument("--output", help="overlay video (.mkv or .avi: playable even if the stream is killed)")
    parser.add_argument("--masks", help="folder for one mask PNG per frame")
    parser.add_argument("--freespace", help="JSON-lines file: per frame, the free-space boundary per column")
    parser.add_argument("--show", action="store_true", help="show the overlay in a window")
    parser.add_argument("--realtime", action="store_true", help="drop frames rather than fall behind")
    parser.add_argument("--smooth", type=float, help="EMA factor ALPHA in [0, 1) for the ground probability")
    add_threads_flag(parser)
    add_backend_flag(parser, default="auto")  # a robot runs what is fastest on its board; the summary says which
    parser.add_argument("--reconnect", action="store_true",
                        help="when the camera, URL or file stops delivering, reopen it with growing waits "
                             "(0.5 s doubling to 8 s) and resume when it returns; the gap is counted")
    parser.add_argument("--reconnect-timeout", type=float, metavar="SECONDS",
                        help="with --reconnect: give up when the source has been gone this long (default: never)")
    add_foxglove_flags(parser)
    parser.add_argument("--max-frames", type=int)
    parser.add_argument("--summary-json", help="also write the summary here")
    parser.add_argument("--fp16", action="store_true",
                        help="fp16 arithmetic (XNNPACK; an fp16 export, on CPUs with fp16 arithmetic)")
    add_no_amx_flag(parser)
    args = parser.parse_args(argv)
    try:
        args.threads = check_threads(args.threads)
        if args.summary_json:
            check_output_file(args.summary_json, "--summary-json", (".json",))
        if args.reconnect_timeout is not None and not args.reconnect:
            raise UserError("--reconnect-timeout acts with --reconnect only: add --reconnect")
        reconnect = Reconnect(args.reconnect_timeout) if args.reconnect else None
        apply_no_amx_flag(args)
        predictor = load_predictor(args.model, args.threads, args.fp16, args.backend, announce=False)
        view = open_foxglove_view(args)
        on_frame = None if view is None else (
            lambda index, frame, prediction, boundary: view.offer(frame, prediction.mask, boundary))
        try:
            summary = run_stream(predictor, args.source, args.output, args.masks, args.freespace, args.smooth,
                                 args.realtime, args.show, args.max_frames, on_frame=on_frame, reconnect=reconnect,
                                 on_event=lambda message: print(f"source: {message}", file=sys.stderr, flush=True))
        finally:
            if view is not None:
                view.close()
        if view is not None:
            summary["foxglove"] = {"published": view.published, "dropped": view.dropped}
    except (StreamError, UserError) as error:
        if getattr(error, "summary", None):
            print(format_summary(error.summary))
        print(f"error: {error}", file=sys.stderr)
        return 2
    summary["runtime"] = predictor.kind
    print(format_summary(summary))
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
