"""Real-time ground segmentation on a video stream, with overlay and free-space output.

SOURCE is a video file, a camera index (``0``), an image folder or a glob (``'frames/*.png'``).
Capture and writing run in their own threads with bounded queues; inference runs in the caller's
thread. With ``realtime`` frames that arrive while the queue is full are dropped (and counted)
rather than falling behind a live source. Bad frames (undecodable video frames, unreadable
files, empty or wrongly shaped arrays) are counted, named and skipped.

Outputs are kill-safe: the overlay video is Matroska (a killed stream leaves a playable file of
what was written; an MP4 without its closing index is not playable), each free-space line is
flushed as it is written, and each mask is its own PNG. An output that cannot be written stops
the stream with an error naming it; what was written before is kept.

The command-line entry point is ``python -m navseg_keras.stream``.
"""

import glob
import json
import queue
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from navseg_keras.lite.datasets import read_bgr
from navseg_keras.lite.errors import UserError
from navseg_keras.lite.freespace import flicker, freespace_boundary
from navseg_keras.lite.outputs import OutputError, check_output_dir, check_output_file
from navseg_keras.lite.overlay import draw_overlay
from navseg_keras.lite.predictor import Prediction, ground_probability, resize_to
from navseg_keras.lite.quiet import stderr_silenced

STAGES = ("decode", "preprocess", "inference", "postprocess", "write")
VIDEO_SUFFIXES = (".mkv", ".avi")  # containers that stay playable when the writer is killed
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp")
MAX_NAMED = 20  # bad frames named in the summary
_END = object()


class StreamError(UserError):
    """A source or output that cannot be used; the message names it. ``summary`` holds the
    stream's summary when it stopped part-way (an output failed), else None."""

    def __init__(self, message, summary=None):
        super().__init__(message)
        self.summary = summary


@dataclass
class Frame:
    """One decoded frame (``image`` BGR uint8, or None when it could not be decoded) and its name."""

    image: np.ndarray | None
    name: str
    timestamp: float | None = None
    reason: str = ""


def _is_good_frame(frame):
    return (isinstance(frame, np.ndarray) and frame.ndim == 3 and frame.shape[2] == 3
            and frame.shape[0] > 0 and frame.shape[1] > 0 and frame.dtype == np.uint8)


def _describe_bad(frame):
    if not isinstance(frame, np.ndarray):
        return f"not an image array ({type(frame).__name__})"
    return f"array of shape {frame.shape} and dtype {frame.dtype} (expected (H, W, 3) uint8)"


def open_source(source):
    """An iterator of :class:`Frame` for ``source``; raises :class:`StreamError` for a source that
    cannot be opened, before any frame is read.

    ``source`` is a video path, a camera index, a folder of images, a glob, or any iterable of
    frames (numpy BGR arrays; used by the tests to inject bad frames).
    """
    if not isinstance(source, (str, int, Path)):
        return (Frame(f, f"frame {i}") if _is_good_frame(f) else Frame(None, f"frame {i}", reason=_describe_bad(f))
                for i, f in enumerate(source))
    text = str(source)
    if text.isdigit():
        with stderr_silenced():  # OpenCV logs every backend it tries; the error below says it once
            capture = cv2.VideoCapture(int(text))
        if not capture.isOpened():
            raise StreamError(f"--source {text}: no camera with index {text} can be opened (check the "
                              "device, e.g. ls /dev/video*, and that no other program holds it)")
        return _video_frames(capture, f"camera {text}", live=True)
    path = Path(text)
    if path.is_dir() or any(ch in text for ch in "*?["):
        files = sorted(p for p in (path.iterdir() if path.is_dir() else map(Path, glob.glob(text)))
                       if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise StreamError(f"--source {text}: no {'/'.join(IMAGE_SUFFIXES)} images found")
        return _image_frames(files)
    if not path.exists():
        raise StreamError(f"--source {text}: no such file, folder or camera")
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise StreamError(f"--source {text}: OpenCV cannot open it as a video (corrupt or unknown codec)")
    return _video_frames(capture, text)


def _image_frames(files):
    for file in files:
        image = read_bgr(file)  # decoded as training and evaluation decode it
        yield Frame(image, str(file)) if image is not None else Frame(None, str(file), reason="unreadable image")


def _video_frames(capture, name, live=False):
    total = -1 if live else int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    index = 0
    try:
        while True:
            ok, image = capture.read()
            if not ok:
                # A file may still hold frames after an undecodable one: skip it, count it.
                if total > 0 and index < total - 1:
                    yield Frame(None, f"{name} frame {index}", reason="undecodable frame")
                    index += 1
                    continue
                return
            yield Frame(image, f"{name} frame {index}", capture.get(cv2.CAP_PROP_POS_MSEC) / 1000.0)
            index += 1
    finally:
        capture.release()


@dataclass
class StreamStats:
    frames_read: int = 0
    frames_processed: int = 0
    bad_frames: int = 0
    bad_frame_names: list = field(default_factory=list)  # "name: reason", the first MAX_NAMED
    dropped_frames: int = 0
    frames_written: int = 0
    frames_resized: int = 0  # overlay frames of another size than the first, resized to it in the video
    stage_ms: dict = field(default_factory=lambda: {s: [] for s in STAGES})
    started: float = field(default_factory=time.perf_counter)
    first_frame_s: float | None = None
    flicker: list = field(default_factory=list)
    interrupted: bool = False

    def count_bad(self, frame):
        self.bad_frames += 1
        if len(self.bad_frame_names) < MAX_NAMED:
            self.bad_frame_names.append(f"{frame.name}: {frame.reason}")

    def summary(self):
        elapsed = time.perf_counter() - self.started
        stages = {s: {"mean_ms": round(float(np.mean(v)), 3) if v else None,
                      "p90_ms": round(float(np.percentile(v, 90)), 3) if v else None}
                  for s, v in self.stage_ms.items()}
        return {
            "frames_read": self.frames_read, "frames_processed": self.frames_processed,
            "frames_written": self.frames_written,
            "frames_resized": self.frames_resized,
            "bad_frames_skipped": self.bad_frames, "bad_frames": list(self.bad_frame_names),
            "frames_dropped": self.dropped_frames, "stages": stages,
            "end_to_end_fps": round(self.frames_processed / elapsed, 2) if elapsed > 0 else 0.0,
            "model_only_fps": round(1000.0 / stages["inference"]["mean_ms"], 2)
            if stages["inference"]["mean_ms"] else None,
            "seconds_to_first_frame": None if self.first_frame_s is None else round(self.first_frame_s, 3),
            "mean_flicker": round(float(np.mean(self.flicker)), 5) if self.flicker else None,
            "interrupted": self.interrupted,
        }


def format_summary(summary):
    lines = [f"frames read {summary['frames_read']}, processed {summary['frames_processed']}, "
             f"written {summary['frames_written']}, bad skipped {summary['bad_frames_skipped']}, "
             f"dropped {summary['frames_dropped']}"
             + (f", resized to the first frame's size {summary['frames_resized']}" if summary.get("frames_resized") else "")]
    for name in summary["bad_frames"]:
        lines.append(f"  skipped {name}")
    if summary["bad_frames_skipped"] > len(summary["bad_frames"]):
        lines.append(f"  ... and {summary['bad_frames_skipped'] - len(summary['bad_frames'])} more")
    for stage, values in summary["stages"].items():
        if values["mean_ms"] is not None:
            lines.append(f"  {stage:<12} mean {values['mean_ms']:8.2f} ms   p90 {values['p90_ms']:8.2f} ms")
    lines.append(f"end-to-end {summary['end_to_end_fps']} fps; model only {summary['model_only_fps']} fps; "
                 f"first frame after {summary['seconds_to_first_frame']} s; mean flicker {summary['mean_flicker']}")
    return "\n".join(lines)


def check_outputs(output=None, masks_dir=None, freespace=None):
    """Refuses, before any frame is read, outputs that cannot be written (naming the path and the fix)."""
    if output is not None:
        output = Path(output)
        if output.suffix.lower() not in VIDEO_SUFFIXES:
            raise StreamError(f"--output {output}: write Matroska ({output.with_suffix('.mkv')}) or AVI; an "
                              f"{output.suffix or 'unsuffixed'} file is unplayable if the stream is killed before "
                              "it closes (convert afterwards, e.g. ffmpeg -i out.mkv -c copy out.mp4)")
    try:
        if output is not None:
            check_output_file(output, "--output")
        if freespace is not None:
            check_output_file(freespace, "--freespace")
        if masks_dir is not None:
            check_output_dir(masks_dir, "--masks")
    except OutputError as error:
        raise StreamError(str(error)) from None
    if masks_dir is not None:
        earlier = sorted(p.name for p in Path(masks_dir).glob("[0-9]*.png"))
        if earlier:  # its numbered files would mix with this run's: refuse rather than blend two runs
            raise StreamError(f"--masks {masks_dir}: holds {len(earlier)} masks of an earlier run ({earlier[0]}, ...); "
                              "empty the folder or choose another one")


class _Writer(threading.Thread):
    """Writes overlays, masks and free-space lines; the first failure stops it and is reported."""

    def __init__(self, items, stats, output=None, masks_dir=None, freespace=None, fps=25.0):
        super().__init__(daemon=True)
        self.items, self.stats, self.fps = items, stats, fps
        self.output, self.video, self.video_size = output, None, None
        self.masks_dir = Path(masks_dir) if masks_dir else None
        self.freespace = open(freespace, "w") if freespace else None  # an earlier run's file is replaced
        self.failure = None  # the first write error, as a message; the main loop stops on it

    def run(self):
        while True:
            item = self.items.get()
            if item is _END:
                break
            if self.failure is not None:
                continue  # drain the queue, write nothing more
            start = time.perf_counter()
            try:
                self._write(*item)
                self.stats.frames_written += 1
            except (OSError, cv2.error) as error:
                self.failure = f"writing frame {item[0]} failed: {error}; the frames before it are kept"
            self.stats.stage_ms["write"].append((time.perf_counter() - start) * 1000)
        if self.video is not None:
            self.video.release()
        if self.freespace is not None:
            self.freespace.close()

    def _write(self, index, timestamp, frame_bgr, mask, boundary, fps_now):
        if self.freespace is not None:
            self.freespace.write(json.dumps({
                "frame": index, "timestamp": timestamp, "boundary": boundary.tolist(),
                "ground_fraction": round(float(mask.mean()), 5)}) + "\n")
            self.freespace.flush()  # a later failure or kill keeps every line already written
        if self.masks_dir is not None:
            path = self.masks_dir / f"{index:06d}.png"
            if not cv2.imwrite(str(path), mask * 255):
                raise OSError(f"cannot write {path}")
        if self.output is not None:
            drawn = draw_overlay(frame_bgr, mask, boundary, fps_now)
            if self.video is not None and drawn.shape[:2] != self.video_size:
                # OpenCV's writer drops a frame of another size without a word: fit it to the first one's
                drawn = cv2.resize(drawn, self.video_size[::-1], interpolation=cv2.INTER_AREA)
                self.stats.frames_resized += 1
            if self.video is None:
                height, width = drawn.shape[:2]
                self.video_size = (height, width)
                video = cv2.VideoWriter(str(self.output), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (width, height))
                if not video.isOpened():
                    raise OSError(f"OpenCV cannot open {self.output} for writing")
                self.video = video
            self.video.write(drawn)


def _reader(frames, slots, stats, realtime, stop):
    iterator = iter(frames)
    try:
        while not stop.is_set():
            start = time.perf_counter()  # the source decodes inside next()
            try:
                frame = next(iterator)
            except StopIteration:
                break
            stats.frames_read += 1
            if frame.image is None:
                stats.count_bad(frame)
                continue
            item = (stats.frames_read - 1, frame, (time.perf_counter() - start) * 1000)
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
    """Segments every frame of ``source`` with ``predictor`` (a :class:`~navseg_keras.lite.predictor.Predictor`).

    Returns the summary dict (see :class:`StreamStats`). Raises :class:`StreamError` for a source
    or output that cannot be used (before the first frame), or when writing an output fails.
    """
    if smooth is not None and not 0.0 <= smooth < 1.0:
        raise StreamError(f"--smooth {smooth}: expected ALPHA in [0, 1)")
    if max_frames is not None and max_frames < 1:
        raise StreamError(f"--max-frames {max_frames}: give at least 1 (leave it out for every frame)")
    check_outputs(output, masks_dir, freespace)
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
        while writer.failure is None:
            item = slots.get()
            if item is _END:
                break
            index, frame, decode_ms = item
            frame_bgr = frame.image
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
            probability = resize_to(probability, frame_bgr.shape[:2])
            mask = (probability > 0.5).astype(np.uint8)
            boundary = freespace_boundary(mask)
            if previous is not None and previous.shape == mask.shape:
                stats.flicker.append(flicker(previous, mask))
            previous = mask
            t3 = time.perf_counter()
            fps_now = 1.0 / max(1e-9, t3 - window)
            window = t3
            if output or masks_dir or freespace:
                outputs.put((index, frame.timestamp, frame_bgr, mask, boundary, fps_now))
            # Counted once handed to the writer, so an interrupt never reports a frame it dropped.
            stats.stage_ms["preprocess"].append((t1 - t0) * 1000)
            stats.stage_ms["inference"].append((t2 - t1) * 1000)
            stats.stage_ms["postprocess"].append((t3 - t2) * 1000)
            stats.frames_processed += 1
            if stats.first_frame_s is None:
                stats.first_frame_s = t3 - stats.started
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
    if writer.failure is not None:
        raise StreamError(writer.failure, stats.summary())
    if stats.frames_read == 0 and not stats.interrupted:
        raise StreamError(f"--source {source}: yielded no frames (an empty video, folder or glob, or a camera "
                          "that delivered nothing); check the source")
    return stats.summary()


def _show(image):
    try:
        cv2.imshow("navseg", image)
        if cv2.waitKey(1) & 0xFF in (27, ord("q")):
            raise KeyboardInterrupt
    except cv2.error:
        raise StreamError("--show needs an OpenCV build with a GUI (opencv-python, not the headless "
                          "wheel) and a display; use --output instead") from None
