"""Real-time ground segmentation on a video stream, with overlay and free-space output.

``python -m navseg_keras.stream --model M.tflite --source SOURCE [--output out.mp4]
[--masks DIR] [--freespace out.jsonl] [--show] [--realtime] [--smooth ALPHA] [--threads N]``

SOURCE is a video file, a camera index (``0``), an image folder or a glob (``'frames/*.png'``).
Capture and writing run in their own threads with bounded queues; inference runs in the main
thread. With ``--realtime`` frames that arrive while the queue is full are dropped (and counted)
rather than falling behind a live source. Bad frames (unreadable files, empty or wrongly shaped
arrays) are counted and skipped. Ctrl-C ends cleanly; the summary is printed either way.

A ``.tflite`` model runs on LiteRT without importing TensorFlow; a ``.keras`` model is accepted too.
"""

import argparse
import glob
import json
import queue
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from navseg_keras.cli import UserError, add_no_amx_flag, apply_no_amx_flag
from navseg_keras.runtime import Prediction, RuntimeModelError, SegmentationRuntime, ground_probability
from navseg_keras.viz import overlay

STAGES = ("decode", "preprocess", "inference", "postprocess", "write")
_END = object()


class StreamError(Exception):
    """A source or output that cannot be used; the message names it."""


def freespace_boundary(mask):
    """Per column, the row where ground connected to the bottom edge ends.

    Returns an int array of length W: the smallest row index ``r`` such that rows ``r .. H-1``
    of that column are all ground; ``H`` where the bottom pixel is not ground (no free space).
    """
    mask = np.asarray(mask).astype(bool)
    height = mask.shape[0]
    from_bottom = mask[::-1]
    run = np.where(from_bottom.all(axis=0), height, np.argmin(from_bottom, axis=0))
    return (height - run).astype(np.int32)


def flicker(previous_mask, mask):
    """Fraction of pixels whose class differs between two consecutive masks."""
    return float(np.mean(np.asarray(previous_mask) != np.asarray(mask)))


class KerasPredictor:
    """A ``.keras`` model behind the runtime's ``predict`` interface (imports TensorFlow)."""

    def __init__(self, path, threads=2):
        from navseg_keras._backend import set_tf_threads, tf
        from navseg_keras.io import load_keras_model

        set_tf_threads(threads)
        model = load_keras_model(path, compile=False)
        self.input_size = tuple(model.input_shape[1:3])
        self._fn = tf.function(lambda x: model(x, training=False))

    def preprocess(self, frame_rgb):
        height, width = self.input_size
        if frame_rgb.shape[:2] != (height, width):
            frame_rgb = cv2.resize(frame_rgb, (width, height), interpolation=cv2.INTER_LINEAR)
        return (frame_rgb.astype(np.float32) / 255.0)[None]

    def logits(self, batch):
        return self._fn(batch).numpy()


def load_predictor(path, threads=2, fp16=False):
    path = Path(path)
    if fp16 and path.suffix != ".tflite":
        raise StreamError(f"--fp16 runs a .tflite file with fp16 arithmetic; {path} is not one")
    if path.suffix == ".tflite":
        try:
            return SegmentationRuntime(path, num_threads=threads, fp16=fp16)
        except RuntimeModelError as error:
            raise StreamError(str(error)) from None
    if path.suffix == ".keras":
        from navseg_keras.cli import UserError

        try:
            return KerasPredictor(path, threads)
        except UserError as error:
            raise StreamError(str(error)) from None
    raise StreamError(f"--model {path}: expected a .tflite or .keras file")


def _is_good_frame(frame):
    return (isinstance(frame, np.ndarray) and frame.ndim == 3 and frame.shape[2] == 3
            and frame.shape[0] > 0 and frame.shape[1] > 0 and frame.dtype == np.uint8)


def open_source(source):
    """An iterator of ``(frame BGR uint8 or None for a bad frame, timestamp seconds)``.

    ``source`` is a video path, a camera index, a folder of images, a glob, or any iterable of
    frames (numpy arrays; used by the tests to inject bad frames).
    """
    if not isinstance(source, (str, int, Path)):
        return ((frame if _is_good_frame(frame) else None, None) for frame in source)
    text = str(source)
    if text.isdigit():
        return _video_frames(cv2.VideoCapture(int(text)), f"camera {text}", live=True)
    path = Path(text)
    if path.is_dir() or any(ch in text for ch in "*?["):
        files = sorted(p for p in (path.iterdir() if path.is_dir() else map(Path, glob.glob(text)))
                       if p.suffix.lower() in (".png", ".jpg", ".jpeg", ".bmp"))
        if not files:
            raise StreamError(f"--source {text}: no .png/.jpg images found")
        return ((cv2.imread(str(f), cv2.IMREAD_COLOR), None) for f in files)
    if not path.exists():
        raise StreamError(f"--source {text}: no such file, folder or camera")
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise StreamError(f"--source {text}: OpenCV cannot open it as a video (corrupt or unknown codec)")
    return _video_frames(capture, text)


def _video_frames(capture, name, live=False):
    if not capture.isOpened():
        raise StreamError(f"--source {name}: cannot be opened")
    total = int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) if not live else -1
    index = 0
    try:
        while True:
            ok, frame = capture.read()
            if not ok:
                # A file may still hold frames after an undecodable one: skip it, count it.
                if total > 0 and index < total - 1:
                    index += 1
                    yield None, None
                    continue
                return
            index += 1
            yield frame, capture.get(cv2.CAP_PROP_POS_MSEC) / 1000.0
    finally:
        capture.release()


@dataclass
class StreamStats:
    frames_read: int = 0
    frames_processed: int = 0
    bad_frames: int = 0
    dropped_frames: int = 0
    write_errors: int = 0
    stage_ms: dict = field(default_factory=lambda: {s: [] for s in STAGES})
    started: float = field(default_factory=time.perf_counter)
    first_frame_s: float | None = None
    flicker: list = field(default_factory=list)
    interrupted: bool = False

    def summary(self):
        elapsed = time.perf_counter() - self.started
        stages = {s: {"mean_ms": round(float(np.mean(v)), 3) if v else None,
                      "p90_ms": round(float(np.percentile(v, 90)), 3) if v else None}
                  for s, v in self.stage_ms.items()}
        return {
            "frames_read": self.frames_read, "frames_processed": self.frames_processed,
            "bad_frames_skipped": self.bad_frames, "frames_dropped": self.dropped_frames,
            "write_errors": self.write_errors, "stages": stages,
            "end_to_end_fps": round(self.frames_processed / elapsed, 2) if elapsed > 0 else 0.0,
            "model_only_fps": round(1000.0 / stages["inference"]["mean_ms"], 2)
            if stages["inference"]["mean_ms"] else None,
            "seconds_to_first_frame": None if self.first_frame_s is None else round(self.first_frame_s, 3),
            "mean_flicker": round(float(np.mean(self.flicker)), 5) if self.flicker else None,
            "interrupted": self.interrupted,
        }


def format_summary(summary):
    lines = [f"frames read {summary['frames_read']}, processed {summary['frames_processed']}, "
             f"bad skipped {summary['bad_frames_skipped']}, dropped {summary['frames_dropped']}, "
             f"write errors {summary['write_errors']}"]
    for stage, values in summary["stages"].items():
        if values["mean_ms"] is not None:
            lines.append(f"  {stage:<12} mean {values['mean_ms']:8.2f} ms   p90 {values['p90_ms']:8.2f} ms")
    lines.append(f"end-to-end {summary['end_to_end_fps']} fps; model only {summary['model_only_fps']} fps; "
                 f"first frame after {summary['seconds_to_first_frame']} s; mean flicker {summary['mean_flicker']}")
    return "\n".join(lines)


class _Writer(threading.Thread):
    """Writes overlays, masks and free-space lines; a failing output is reported, not fatal."""

    def __init__(self, items, stats, output=None, masks_dir=None, freespace=None, fps=25.0):
        super().__init__(daemon=True)
        self.items, self.stats, self.fps = items, stats, fps
        self.output, self.video = output, None
        self.masks_dir = Path(masks_dir) if masks_dir else None
        self.freespace = open(freespace, "a") if freespace else None
        self.errors = []

    def _fail(self, what, error):
        self.stats.write_errors += 1
        if len(self.errors) < 5:
            self.errors.append(f"{what}: {error}")

    def run(self):
        while True:
            item = self.items.get()
            if item is _END:
                break
            start = time.perf_counter()
            index, timestamp, frame_bgr, mask, boundary, fps_now = item
            if self.freespace is not None:
                try:
                    self.freespace.write(json.dumps({
                        "frame": index, "timestamp": timestamp, "boundary": boundary.tolist(),
                        "ground_fraction": round(float(mask.mean()), 5)}) + "\n")
                    self.freespace.flush()  # a later failure keeps every line already written
                except OSError as error:
                    self._fail("free-space file", error)
            if self.masks_dir is not None:
                try:
                    if not cv2.imwrite(str(self.masks_dir / f"{index:06d}.png"), mask * 255):
                        raise OSError("cv2.imwrite returned False")
                except (OSError, cv2.error) as error:
                    self._fail("mask file", error)
            if self.output is not None:
                try:
                    self._write_video(frame_bgr, mask, boundary, fps_now)
                except (OSError, cv2.error) as error:
                    self._fail("video output", error)
            self.stats.stage_ms["write"].append((time.perf_counter() - start) * 1000)
        if self.video is not None:
            self.video.release()
        if self.freespace is not None:
            self.freespace.close()

    def _write_video(self, frame_bgr, mask, boundary, fps_now):
        drawn = draw_overlay(frame_bgr, mask, boundary, fps_now)
        if self.video is None:
            height, width = drawn.shape[:2]
            video = cv2.VideoWriter(str(self.output), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (width, height))
            if not video.isOpened():
                raise OSError(f"cannot open {self.output} for writing")
            self.video = video
        self.video.write(drawn)


def draw_overlay(frame_bgr, mask, boundary, fps_now=None):
    """The frame with the ground mask, the free-space boundary and the fps drawn on it (BGR)."""
    rgb = overlay(cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2RGB), mask)
    out = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    points = np.stack([np.arange(len(boundary)), np.clip(boundary, 0, len(mask) - 1)], axis=1).astype(np.int32)
    cv2.polylines(out, [points], False, (0, 0, 255), 2)
    if fps_now is not None:
        cv2.putText(out, f"{fps_now:5.1f} fps", (10, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2)
    return out


def _reader(frames, slots, stats, realtime, stop):
    iterator = iter(frames)
    try:
        while not stop.is_set():
            start = time.perf_counter()  # the source decodes inside next()
            try:
                frame, timestamp = next(iterator)
            except StopIteration:
                break
            stats.frames_read += 1
            if frame is None:
                stats.bad_frames += 1
                continue
            decode_ms = (time.perf_counter() - start) * 1000
            item = (stats.frames_read - 1, timestamp, frame, decode_ms)
            if realtime:
                try:
                    slots.put_nowait(item)
                except queue.Full:
                    stats.dropped_frames += 1
            else:
                while not stop.is_set():
                    try:
                        slots.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        continue
    finally:
        slots.put(_END)


def run_stream(predictor, source, output=None, masks_dir=None, freespace=None, smooth=None, realtime=False,
               show=False, max_frames=None, queue_size=4, on_frame=None):
    """Segments every frame of ``source``; returns the summary dict (see :class:`StreamStats`)."""
    if smooth is not None and not 0.0 <= smooth < 1.0:
        raise StreamError(f"--smooth {smooth}: expected ALPHA in [0, 1)")
    if masks_dir:
        Path(masks_dir).mkdir(parents=True, exist_ok=True)
    frames = open_source(source)
    stats = StreamStats()
    slots, outputs = queue.Queue(queue_size), queue.Queue(queue_size * 4)
    stop = threading.Event()
    reader = threading.Thread(target=_reader, args=(frames, slots, stats, realtime, stop), daemon=True)
    writer = _Writer(outputs, stats, output, masks_dir, freespace)
    reader.start()
    writer.start()
    smoothed, previous = None, None
    window = time.perf_counter()
    try:
        while True:
            item = slots.get()
            if item is _END:
                break
            index, timestamp, frame_bgr, decode_ms = item
            stats.stage_ms["decode"].append(decode_ms)
            t0 = time.perf_counter()
            batch = predictor.preprocess(cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2RGB))
            t1 = time.perf_counter()
            logits = predictor.logits(batch)[0]
            t2 = time.perf_counter()
            probability = ground_probability(logits)
            if smooth:
                smoothed = probability if smoothed is None else smooth * smoothed + (1 - smooth) * probability
                probability = smoothed
            if probability.shape != frame_bgr.shape[:2]:
                probability = cv2.resize(probability, (frame_bgr.shape[1], frame_bgr.shape[0]),
                                         interpolation=cv2.INTER_LINEAR)
            mask = (probability > 0.5).astype(np.uint8)
            boundary = freespace_boundary(mask)
            if previous is not None and previous.shape == mask.shape:
                stats.flicker.append(flicker(previous, mask))
            previous = mask
            t3 = time.perf_counter()
            stats.stage_ms["preprocess"].append((t1 - t0) * 1000)
            stats.stage_ms["inference"].append((t2 - t1) * 1000)
            stats.stage_ms["postprocess"].append((t3 - t2) * 1000)
            stats.frames_processed += 1
            if stats.first_frame_s is None:
                stats.first_frame_s = t3 - stats.started
            fps_now = 1.0 / max(1e-9, t3 - window)
            window = t3
            if output or masks_dir or freespace:
                outputs.put((index, timestamp, frame_bgr, mask, boundary, fps_now))
            if on_frame is not None:
                on_frame(index, frame_bgr, Prediction(mask, probability), boundary)
            if show:
                _show(draw_overlay(frame_bgr, mask, boundary, fps_now))
            if max_frames is not None and stats.frames_processed >= max_frames:
                break
    except KeyboardInterrupt:
        stats.interrupted = True
    finally:
        stop.set()
        outputs.put(_END)
        writer.join()
        reader.join(timeout=2)
    summary = stats.summary()
    summary["write_error_messages"] = writer.errors
    return summary


def _show(image):
    try:
        cv2.imshow("navseg", image)
        if cv2.waitKey(1) & 0xFF in (27, ord("q")):
            raise KeyboardInterrupt
    except cv2.error:
        raise StreamError("--show needs an OpenCV build with a GUI (opencv-python, not the headless "
                          "wheel) and a display; use --output instead") from None


def main(argv=None) -> int:
    import sys

    parser = argparse.ArgumentParser(prog="python -m navseg_keras.stream", description=__doc__.splitlines()[0])
    parser.add_argument("--model", required=True, help=".tflite (LiteRT, no TensorFlow) or .keras")
    parser.add_argument("--source", required=True, help="video file, camera index, image folder or glob")
    parser.add_argument("--output", help="overlay video (.mp4)")
    parser.add_argument("--masks", help="folder for one mask PNG per frame")
    parser.add_argument("--freespace", help="JSON-lines file: per frame, the free-space boundary per column")
    parser.add_argument("--show", action="store_true", help="show the overlay in a window")
    parser.add_argument("--realtime", action="store_true", help="drop frames rather than fall behind")
    parser.add_argument("--smooth", type=float, help="EMA factor ALPHA in [0, 1) for the ground probability")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--max-frames", type=int)
    parser.add_argument("--summary-json", help="also write the summary here")
    parser.add_argument("--fp16", action="store_true",
                        help="fp16 arithmetic (XNNPACK; an fp16 export, on CPUs with fp16 arithmetic)")
    add_no_amx_flag(parser)
    args = parser.parse_args(argv)
    try:
        apply_no_amx_flag(args)
        predictor = load_predictor(args.model, args.threads, args.fp16)
        summary = run_stream(predictor, args.source, args.output, args.masks, args.freespace, args.smooth,
                             args.realtime, args.show, args.max_frames)
    except (StreamError, UserError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(format_summary(summary))
    for message in summary["write_error_messages"]:
        print(f"warning: {message}", file=sys.stderr)
    if args.summary_json:
        Path(args.summary_json).write_text(json.dumps(summary, indent=2))
    return 130 if summary["interrupted"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
